"""The ball world's state: everything that changes from one step to the next."""

from __future__ import annotations

import jax
import jax.numpy as jnp
from flax import struct

from jaxplan.params import EnvParams


@struct.dataclass
class EnvState:
    """One world; positions in metres in the arena frame, velocities in m/s."""

    robot_pos: jax.Array  # (2,) float32
    robot_vel: jax.Array  # (2,) float32, velocity of the last action
    obstacle_pos: jax.Array  # (N, 2) float32
    obstacle_vel: jax.Array  # (N, 2) float32; zero for static obstacles
    obstacle_radius: jax.Array  # (N,) float32, m
    obstacle_active: jax.Array  # (N,) bool; inactive slots are ignored everywhere
    obstacle_prev_pos: jax.Array  # (N, 2) float32, positions one step earlier
    goal: jax.Array  # (2,) float32
    path: jax.Array  # (K, 2) float32 reference polyline; unused tail points repeat the last one
    time: jax.Array  # () int32, steps since reset
    collided: jax.Array  # () bool, the last step touched an obstacle or the arena's edge
    reached_goal: jax.Array  # () bool, the last step reached the goal


def new_state(
    params: EnvParams,
    robot_pos: jax.Array,
    goal: jax.Array,
    obstacle_pos: jax.Array,
    obstacle_vel: jax.Array,
    obstacle_radius: jax.Array,
    obstacle_active: jax.Array,
    path: jax.Array | None = None,
) -> EnvState:
    """A freshly reset state; `path` defaults to the straight segment robot_pos -> goal.

    A path shorter than params.max_path_points is padded by repeating its last point.
    """
    robot_pos = jnp.asarray(robot_pos, jnp.float32)
    goal = jnp.asarray(goal, jnp.float32)
    path = jnp.stack([robot_pos, goal]) if path is None else jnp.asarray(path, jnp.float32)
    if path.shape[0] > params.max_path_points:
        raise ValueError(f"path has {path.shape[0]} points, more than EnvParams.max_path_points="
                         f"{params.max_path_points}")
    padding = jnp.broadcast_to(path[-1], (params.max_path_points - path.shape[0], 2))
    obstacle_pos = jnp.asarray(obstacle_pos, jnp.float32)
    if obstacle_pos.shape != (params.max_obstacles, 2):
        raise ValueError(f"obstacle_pos must have shape ({params.max_obstacles}, 2) (EnvParams.max_obstacles), "
                         f"got {obstacle_pos.shape}")
    return EnvState(
        robot_pos=robot_pos,
        robot_vel=jnp.zeros(2, jnp.float32),
        obstacle_pos=obstacle_pos,
        obstacle_vel=jnp.asarray(obstacle_vel, jnp.float32),
        obstacle_radius=jnp.asarray(obstacle_radius, jnp.float32),
        obstacle_active=jnp.asarray(obstacle_active, bool),
        obstacle_prev_pos=obstacle_pos,
        goal=goal,
        path=jnp.concatenate([path, padding]),
        time=jnp.zeros((), jnp.int32),
        collided=jnp.zeros((), bool),
        reached_goal=jnp.zeros((), bool),
    )
