"""An on-device circular replay buffer over arbitrary pytrees, sampled as short sequences.

Items are stored per environment along time, (num_envs, capacity // num_envs, ...), so a
sample can be a few consecutive steps of one environment. That is what lets the DQN store
each world state once: the state before step t is the state after step t - 1 (or a reset
regenerated from its key), so no next-observation copy is kept.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable
from typing import Any

import chex
import jax
import jax.numpy as jnp
from flax import struct


@struct.dataclass
class ReplayState:
    """The buffer's arrays and how many steps have been added."""

    items: Any  # pytree of (num_envs, slots, ...) arrays
    added: jax.Array  # () int32, steps added so far (each step is num_envs items)


@dataclasses.dataclass(frozen=True)
class ReplayBuffer:
    """Pure functions over ReplayState with sizes bound; made by `make_replay_buffer`."""

    init: Callable[[Any], ReplayState]
    add: Callable[[ReplayState, Any], ReplayState]
    sample: Callable[[ReplayState, jax.Array], Any]
    sample_indices: Callable[[ReplayState, jax.Array], tuple[jax.Array, jax.Array]]
    take: Callable[[Any, jax.Array, jax.Array], Any]
    can_sample: Callable[[ReplayState], jax.Array]
    capacity: int
    num_envs: int
    batch_size: int
    sequence_length: int

    @property
    def slots(self) -> int:
        """Steps kept per environment."""
        return self.capacity // self.num_envs


def make_replay_buffer(capacity: int, num_envs: int, batch_size: int, sequence_length: int = 1) -> ReplayBuffer:
    """A circular buffer of `capacity` items, added `num_envs` at a time (one per env).

    `sample` draws `batch_size` windows of `sequence_length` consecutive steps of one
    environment, uniformly among the windows fully in the buffer, and returns the item
    pytree with leading axes (batch_size, sequence_length). Sizes are checked here, before
    anything is traced.
    """
    for name, value, low in (("capacity", capacity, 1), ("num_envs", num_envs, 1), ("batch_size", batch_size, 1),
                             ("sequence_length", sequence_length, 1)):
        if not isinstance(value, int) or value < low:
            raise ValueError(f"replay {name} must be an integer >= {low}, got {value!r}")
    if capacity % num_envs:
        raise ValueError(f"replay capacity ({capacity}) must be a multiple of num_envs ({num_envs})")
    slots = capacity // num_envs
    if slots < sequence_length + 1:
        raise ValueError(f"replay capacity / num_envs ({slots}) must exceed sequence_length ({sequence_length})")
    if batch_size > capacity:
        raise ValueError(f"batch_size ({batch_size}) must not exceed the replay capacity ({capacity})")

    def init(example_item: Any) -> ReplayState:
        """Zeroed storage shaped like one step's items, (num_envs, ...) per leaf."""
        chex.assert_tree_shape_prefix(example_item, (num_envs,))
        items = jax.tree.map(lambda x: jnp.zeros((num_envs, slots) + x.shape[1:], x.dtype), example_item)
        return ReplayState(items=items, added=jnp.zeros((), jnp.int32))

    def add(state: ReplayState, step_items: Any) -> ReplayState:
        """Write one step's items (num_envs, ...) over the oldest slot."""
        column = state.added % slots
        items = jax.tree.map(lambda store, x: store.at[:, column].set(x.astype(store.dtype)), state.items, step_items)
        return ReplayState(items=items, added=state.added + 1)

    def can_sample(state: ReplayState) -> jax.Array:
        return state.added >= sequence_length

    def sample_indices(state: ReplayState, key: jax.Array) -> tuple[jax.Array, jax.Array]:
        """Where `sample` reads: env (batch_size,) and slot columns (batch_size, sequence_length)."""
        key_env, key_start = jax.random.split(key)
        filled = jnp.minimum(state.added, slots)
        oldest = jnp.where(state.added > slots, state.added % slots, 0)
        env = jax.random.randint(key_env, (batch_size,), 0, num_envs)
        offset = jax.random.randint(key_start, (batch_size,), 0, jnp.maximum(filled - sequence_length + 1, 1))
        return env, (oldest + offset[:, None] + jnp.arange(sequence_length)) % slots

    def take(items: Any, env: jax.Array, columns: jax.Array) -> Any:
        """The windows at those indices, from items laid out (envs, slots, ...)."""
        return jax.tree.map(lambda store: store[env[:, None], columns], items)

    def sample(state: ReplayState, key: jax.Array) -> Any:
        """(batch_size, sequence_length, ...) windows; call only when can_sample holds."""
        return take(state.items, *sample_indices(state, key))

    return ReplayBuffer(init, add, sample, sample_indices, take, can_sample, capacity, num_envs, batch_size,
                        sequence_length)
