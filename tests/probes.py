"""Probe environments for the DQN (flat observations, gymnax-style step with auto-reset).

Each has a known optimal Q, so a learner that fails one has a located bug.
"""

from __future__ import annotations

import dataclasses

import jax
import jax.numpy as jnp
from flax import struct

from jaxplan.world import spaces


@struct.dataclass
class ProbeState:
    obs: jax.Array  # (1,) float32
    time: jax.Array  # () int32


@struct.dataclass
class ProbeParams:
    reward_scale: float = 1.0  # every reward is multiplied by it: a traced env param with a known effect on Q


@dataclasses.dataclass(frozen=True)
class Probe:
    """kind:
    'constant': one step, reward 1, then the episode ends.             Q = 1.
    'observed': one step, obs is +-1 at random, reward = obs.           Q(obs) = obs.
    'two_step': obs 0 -> obs 1 (reward 0) -> end (reward 1).            Q(0) = gamma, Q(1) = 1.
    'time_limit': reward 1 every step, never terminal, truncated at 3.  Q = 1 / (1 - gamma).
    """

    kind: str
    num_actions: int = 1
    default_params: ProbeParams = ProbeParams()

    def action_space(self, params=None):
        return spaces.Discrete(self.num_actions)

    def reset(self, key, params=None):
        obs = jnp.zeros(1, jnp.float32)
        if self.kind == "observed":
            obs = jnp.where(jax.random.bernoulli(key), 1.0, -1.0)[None].astype(jnp.float32)
        state = ProbeState(obs=obs, time=jnp.zeros((), jnp.int32))
        return state.obs, state

    def step(self, key, state, action, params=None):
        time = state.time + 1
        if self.kind == "constant":
            reward, terminated, next_obs = jnp.float32(1.0), jnp.array(True), state.obs
        elif self.kind == "observed":
            reward, terminated, next_obs = state.obs[0], jnp.array(True), state.obs
        elif self.kind == "two_step":
            reward = jnp.where(state.obs[0] > 0.5, 1.0, 0.0).astype(jnp.float32)
            terminated = state.obs[0] > 0.5
            next_obs = jnp.ones(1, jnp.float32)
        else:
            reward, terminated, next_obs = jnp.float32(1.0), jnp.array(False), state.obs
        reward = reward * (1.0 if params is None else params.reward_scale)
        truncated = (time >= 3) & ~terminated if self.kind == "time_limit" else jnp.array(False)
        done = terminated | truncated
        stepped = ProbeState(obs=next_obs, time=time)
        _, fresh = self.reset(key)
        new = jax.tree.map(lambda a, b: jnp.where(done, a, b), fresh, stepped)
        return new.obs, new, reward, terminated, truncated, {"final_observation": next_obs}
