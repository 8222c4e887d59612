"""Pytree helpers shared by the trainer and the evaluator."""

from __future__ import annotations

from typing import Any

import jax
import jax.numpy as jnp


def select(flag: jax.Array, on_true: Any, on_false: Any) -> Any:
    """Leaf by leaf, `on_true` where `flag` (batch,) holds, else `on_false`; leaves are (batch, ...)."""

    def pick(a: jax.Array, b: jax.Array) -> jax.Array:
        return jnp.where(flag.reshape(flag.shape + (1,) * (a.ndim - flag.ndim)), a, b)

    return jax.tree.map(pick, on_true, on_false)
