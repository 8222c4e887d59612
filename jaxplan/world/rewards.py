"""Reward terms and their composition.

Every term has the signature `(prev_state, action, state, params) -> f32[]` and reads
its weight from EnvParams; `compose` sums terms and clips the total to
[params.reward_min, params.reward_max] ([-6, 10] by default, as in the paper).
"""

from __future__ import annotations

from collections.abc import Callable

import jax
import jax.numpy as jnp

from jaxplan.world import dynamics
from jaxplan.world.geometry import polyline_distance
from jaxplan.world.params import EnvParams
from jaxplan.world.state import EnvState

RewardFn = Callable[[EnvState, jax.Array, EnvState, EnvParams], jax.Array]


def goal(prev_state: EnvState, action: jax.Array, state: EnvState, params: EnvParams) -> jax.Array:
    """params.goal_reward on the step that reaches the goal."""
    return jnp.where(state.reached_goal, params.goal_reward, 0.0).astype(jnp.float32)


def collision(prev_state: EnvState, action: jax.Array, state: EnvState, params: EnvParams) -> jax.Array:
    """params.collision_reward (negative) on the step that touches an obstacle or the edge."""
    return jnp.where(state.collided, params.collision_reward, 0.0).astype(jnp.float32)


def progress(prev_state: EnvState, action: jax.Array, state: EnvState, params: EnvParams) -> jax.Array:
    """Distance to the goal gained this step, times params.progress_weight."""
    before = jnp.linalg.norm(prev_state.robot_pos - prev_state.goal)
    after = jnp.linalg.norm(state.robot_pos - state.goal)
    return params.progress_weight * (before - after)


def deviation(prev_state: EnvState, action: jax.Array, state: EnvState, params: EnvParams) -> jax.Array:
    """Minus the perpendicular distance from the reference trajectory, per second of the step."""
    return -params.deviation_weight * polyline_distance(state.robot_pos, state.path) * params.dt


def time_cost(prev_state: EnvState, action: jax.Array, state: EnvState, params: EnvParams) -> jax.Array:
    """A constant cost per second, so that dawdling never pays."""
    return jnp.asarray(-params.time_weight * params.dt, jnp.float32)


def proximity(prev_state: EnvState, action: jax.Array, state: EnvState, params: EnvParams) -> jax.Array:
    """Minus params.proximity_weight per second for each m by which the nearest obstacle's edge is inside
    params.proximity_distance of the robot's edge: a price on close passes, paid before any contact, so
    that the rare collision is not the only signal that a pass was too tight."""
    inside = jnp.clip(params.proximity_distance - dynamics.clearance(state, params), 0.0, params.proximity_distance)
    return (-params.proximity_weight * inside * params.dt).astype(jnp.float32)


def compose(*terms: RewardFn) -> RewardFn:
    """One reward function: the sum of `terms`, clipped to the params' reward range."""
    if not terms:
        raise ValueError("compose needs at least one reward term")

    def reward(prev_state: EnvState, action: jax.Array, state: EnvState, params: EnvParams) -> jax.Array:
        total = sum(term(prev_state, action, state, params) for term in terms)
        return jnp.clip(total, params.reward_min, params.reward_max).astype(jnp.float32)

    return reward


default_reward = compose(goal, collision, progress, deviation, time_cost, proximity)
"""The default: goal + collision + progress + deviation + time cost + proximity (weight 0 unless set)."""
