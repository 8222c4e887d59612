"""Greedy evaluation on held-out episodes: success, collision and timeout rates, deviation."""

from __future__ import annotations

from collections.abc import Callable

import jax
import jax.numpy as jnp
from flax import struct

from jaxplan import dynamics
from jaxplan.environment import Environment
from jaxplan.geometry import polyline_distance
from jaxplan.params import EnvParams
from jaxplan.state import EnvState
from jaxplan.tree import select

Policy = Callable[[jax.Array, jax.Array, EnvState], jax.Array]  # (key, obs (B, ...), states (B)) -> actions (B,)


@struct.dataclass
class EpisodeStats:
    """Per-episode outcomes of a batch of episodes, each run exactly once."""

    success: jax.Array  # (B,) bool
    collision: jax.Array  # (B,) bool
    timeout: jax.Array  # (B,) bool
    length: jax.Array  # (B,) int32 steps
    episode_return: jax.Array  # (B,) float32
    mean_deviation: jax.Array  # (B,) float32 m, distance to the reference averaged over the episode's steps
    min_clearance: jax.Array  # (B,) float32 m, edge to edge; inf without obstacles


def rollout(env: Environment, params: EnvParams, policy: Policy, key: jax.Array, episodes: int) -> EpisodeStats:
    """Run `episodes` episodes side by side to their end (no auto-reset); jittable."""
    key_reset, key_run = jax.random.split(key)
    states = jax.vmap(env.reset_env, in_axes=(0, None))(jax.random.split(key_reset, episodes), params)
    zeros = jnp.zeros(episodes)
    stats = EpisodeStats(success=zeros > 0, collision=zeros > 0, timeout=zeros > 0,
                         length=jnp.zeros(episodes, jnp.int32), episode_return=zeros, mean_deviation=zeros,
                         min_clearance=jnp.full(episodes, jnp.inf))

    def running(carry):
        _, stats, t, _ = carry
        return (t < params.max_steps) & ~jnp.all(stats.success | stats.collision | stats.timeout)

    def body(carry):
        states, stats, t, key = carry
        key, key_act, key_step = jax.random.split(key, 3)
        live = ~(stats.success | stats.collision | stats.timeout)
        obs = jax.vmap(env.observe, in_axes=(0, None))(states, params)
        actions = policy(key_act, obs, states)  # a policy that ignores obs costs no render under jit
        step = jax.vmap(env.step_env, in_axes=(0, 0, 0, None))
        stepped = step(jax.random.split(key_step, episodes), states, actions, params)
        reward = jax.vmap(env.reward, in_axes=(0, 0, 0, None))(states, actions, stepped, params)
        deviation = jax.vmap(polyline_distance)(stepped.robot_pos, stepped.path)
        clearance = jax.vmap(dynamics.clearance)(stepped)
        _, timeout = env.episode_end(stepped, params)
        stats = EpisodeStats(
            success=stats.success | (live & stepped.reached_goal),
            collision=stats.collision | (live & stepped.collided),
            timeout=stats.timeout | (live & timeout),
            length=stats.length + live.astype(jnp.int32),
            episode_return=stats.episode_return + jnp.where(live, reward, 0.0),
            mean_deviation=stats.mean_deviation + jnp.where(live, deviation, 0.0),
            min_clearance=jnp.where(live, jnp.minimum(stats.min_clearance, clearance), stats.min_clearance))
        states = select(live, stepped, states)
        return states, stats, t + 1, key

    _, stats, _, _ = jax.lax.while_loop(running, body, (states, stats, jnp.int32(0), key_run))
    return stats.replace(mean_deviation=stats.mean_deviation / jnp.maximum(stats.length, 1).astype(jnp.float32))


def summarise(stats: EpisodeStats) -> dict[str, float]:
    """Rates and means over the episodes, as plain floats."""
    return {
        "episodes": int(stats.success.shape[0]),
        "success_rate": float(jnp.mean(stats.success)),
        "collision_rate": float(jnp.mean(stats.collision)),
        "timeout_rate": float(jnp.mean(stats.timeout)),
        "mean_return": float(jnp.mean(stats.episode_return)),
        "mean_length": float(jnp.mean(stats.length)),
        "mean_deviation_m": float(jnp.mean(stats.mean_deviation)),
    }


def greedy_q_policy(network, network_params) -> Policy:
    """argmax_a Q(obs, a)."""
    return lambda key, obs, states: jnp.argmax(network.apply(network_params, obs), -1).astype(jnp.int32)
