"""How a learner's environments are split over a mesh axis, as its code sees them inside `shard_map`.

A learner is written once for all its environments. Under `jaxplan.training.distributed` each device
holds a block of them (`num_envs / count` consecutive envs) and runs the same code on its block;
`Shards` is what that code calls where the block and the whole differ: random draws made for all
envs and cut to the block, sums and means over every block, and batches gathered from every
block. Draws and batches are the whole run's, so a run on any number of devices computes the
same numbers as on one, up to the order of float sums. `Shards()` (no axis) is one block holding
everything, with no collectives: the plain jittable functions, vmappable over seeds.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable
from typing import Any

import jax
import jax.numpy as jnp


@dataclasses.dataclass(frozen=True)
class Shards:
    axis: str | None = None  # the mesh axis the envs are split over; None: one block, no collectives
    count: int = 1  # blocks along it

    def __post_init__(self) -> None:
        if self.count < 1 or (self.axis is None and self.count != 1):
            raise ValueError(f"Shards needs count >= 1, and count 1 without an axis; got {self}")

    def block(self, x: jax.Array) -> jax.Array:
        """This block's rows of an array over all envs (or all of a batch)."""
        if self.axis is None:
            return x
        size = x.shape[0] // self.count
        return jax.lax.dynamic_slice_in_dim(x, jax.lax.axis_index(self.axis) * size, size)

    def sum(self, tree: Any) -> Any:
        return tree if self.axis is None else jax.lax.psum(tree, self.axis)

    def mean(self, tree: Any) -> Any:
        return tree if self.axis is None else jax.lax.pmean(tree, self.axis)

    def gather(self, pick: Callable[[jax.Array], Any], env: jax.Array, local_envs: int) -> Any:
        """`pick(local_env)` at global env indices `env`, each value taken from the block holding
        that env (blocks of `local_envs`): every block gets the whole result. Each block picks with
        clipped indices, zeroes what is not its own and the blocks sum, so every value is copied
        exactly (one nonzero term)."""
        if self.axis is None:
            return pick(env)
        start = jax.lax.axis_index(self.axis) * local_envs
        mine = (env >= start) & (env < start + local_envs)
        picked = pick(jnp.clip(env - start, 0, local_envs - 1))

        def keep_mine(x: jax.Array) -> jax.Array:
            x = x.astype(jnp.uint8) if x.dtype == jnp.bool_ else x
            return jnp.where(mine.reshape(mine.shape + (1,) * (x.ndim - 1)), x, jnp.zeros_like(x))

        summed = jax.lax.psum(jax.tree.map(keep_mine, picked), self.axis)
        return jax.tree.map(lambda total, x: total.astype(x.dtype), summed, picked)


ONE_BLOCK = Shards()
"""Every env in one block: the default, with no collectives."""
