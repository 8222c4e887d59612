"""A flat sensor for MLP learners: the world seen from the robot as one float32 vector.

`dataclasses.replace(env, sensor=features.relative_state)` gives any ball-world env a
`(5 + 5 * max_obstacles,)` observation: the goal's offset, the robot's velocity, the distance to
the reference, and per obstacle slot its offset, velocity and radius (zeros for inactive slots).
Offsets are in arena widths, so every entry is of order one. The image stays the paper's sensor;
this one is what off-the-shelf MLP agents (rejax, SB3) learn from quickly.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp

from jaxplan.world.geometry import polyline_distance
from jaxplan.world.params import EnvParams
from jaxplan.world.state import EnvState


def relative_state(state: EnvState, params: EnvParams) -> jax.Array:
    scale = jnp.maximum(params.arena_width, params.arena_height)
    active = state.obstacle_active[:, None]
    offset = jnp.where(active, state.obstacle_pos - state.robot_pos, 0.0) / scale
    velocity = jnp.where(active, state.obstacle_vel, 0.0)
    radius = jnp.where(state.obstacle_active, state.obstacle_radius, 0.0)
    deviation = polyline_distance(state.robot_pos, state.path) / scale
    return jnp.concatenate([(state.goal - state.robot_pos) / scale, state.robot_vel, deviation[None],
                            offset.ravel(), velocity.ravel(), radius]).astype(jnp.float32)
