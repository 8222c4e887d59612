"""Action and observation spaces, as in gymnax: shape, dtype, bounds and a sampler.

`discrete` and `box` build gymnax's own classes once gymnax has been imported (as it is by
anything that wraps an env with gymnax's wrappers, rejax or PureJaxRL), so their `isinstance`
checks pass; otherwise the classes below, which have gymnax's constructor arguments and
attributes (`n`, `shape`, `dtype`; `low`, `high`, `shape`, `dtype`). Importing gymnax takes
seconds, so jaxplan never does it for you.
"""

from __future__ import annotations

import dataclasses
import sys
from typing import Any

import jax
import jax.numpy as jnp


@dataclasses.dataclass(frozen=True)
class Discrete:
    """Integers 0 .. n - 1."""

    n: int
    dtype: Any = jnp.int32
    shape: tuple[int, ...] = ()

    def sample(self, key: jax.Array) -> jax.Array:
        return jax.random.randint(key, self.shape, 0, self.n, dtype=self.dtype)

    def contains(self, x: jax.Array) -> jax.Array:
        return jnp.all((x >= 0) & (x < self.n))


@dataclasses.dataclass(frozen=True)
class Box:
    """Arrays of a fixed shape and dtype with elementwise bounds."""

    low: float
    high: float
    shape: tuple[int, ...]
    dtype: Any = jnp.float32

    def sample(self, key: jax.Array) -> jax.Array:
        if jnp.issubdtype(self.dtype, jnp.integer):
            return jax.random.randint(key, self.shape, int(self.low), int(self.high) + 1).astype(self.dtype)
        return jax.random.uniform(key, self.shape, self.dtype, self.low, self.high)

    def contains(self, x: jax.Array) -> jax.Array:
        return jnp.all((x >= self.low) & (x <= self.high)) & (x.shape == self.shape)


def _gymnax_spaces():
    """gymnax's spaces module if gymnax is already imported, else None."""
    if "gymnax" not in sys.modules:
        return None
    from gymnax.environments import spaces

    return spaces


def discrete(n: int, dtype: Any = jnp.int32) -> Any:
    """`n` actions: gymnax's `Discrete` once gymnax is imported, else ours."""
    gymnax_spaces = _gymnax_spaces()
    return Discrete(n, dtype) if gymnax_spaces is None else gymnax_spaces.Discrete(n, dtype=dtype)


def box(low: float, high: float, shape: tuple[int, ...], dtype: Any = jnp.float32) -> Any:
    """Bounded arrays: gymnax's `Box` once gymnax is imported, else ours."""
    gymnax_spaces = _gymnax_spaces()
    return Box(low, high, shape, dtype) if gymnax_spaces is None else gymnax_spaces.Box(low, high, shape, dtype)
