"""Motion and collision: a holonomic disk robot among bouncing obstacle disks.

Collisions are swept over the whole step, never sampled at its ends: every motion
in a step is piecewise linear, and for linear relative motion the closest approach
has a closed form (jaxplan.world.geometry.min_distance_linear). No speed or dt lets the
robot pass through an obstacle between two frames.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from jaxplan.world.geometry import fold_into, min_distance_linear, point_segment_distance
from jaxplan.world.params import EnvParams
from jaxplan.world.state import EnvState


class ObstacleMotion(NamedTuple):
    """Where the obstacles go during one step, as a piecewise-linear path.

    Between consecutive knots each obstacle moves in a straight line; the first knot
    is at time 0 (the current positions) and the last at dt.
    """

    knot_time: jax.Array  # (S + 1, N) float32, s from the step's start
    knot_pos: jax.Array  # (S + 1, N, 2) float32, m
    velocity: jax.Array  # (N, 2) float32, m/s at the end of the step


MotionFn = Callable[[jax.Array, EnvState, EnvParams], ObstacleMotion]


def action_directions(params: EnvParams) -> np.ndarray:
    """Velocity of each action as a fraction of robot_speed, (num_actions, 2).

    Action 0 stops; then for each speed fraction, num_headings headings counter-clockwise
    from +x. A static numpy table, so it is a constant under jit.
    """
    angles = 2 * np.pi * np.arange(params.num_headings) / params.num_headings
    unit = np.stack([np.cos(angles), np.sin(angles)], -1)
    moves = [fraction * unit for fraction in params.action_speed_fractions]
    return np.concatenate([np.zeros((1, 2)), *moves]).astype(np.float32)


def action_velocity(action: jax.Array, params: EnvParams) -> jax.Array:
    """The robot's velocity (2,) in m/s for a discrete action."""
    return jnp.asarray(action_directions(params))[action] * params.robot_speed


def bouncing_motion(key: jax.Array, state: EnvState, params: EnvParams) -> ObstacleMotion:
    """Constant velocity, reflected elastically at the arena's edges; static if speed 0.

    Knots sit at each axis's bounce time, so the path is exact for up to one bounce per
    axis and step, which EnvParams validation guarantees.
    """
    del key
    radius = state.obstacle_radius[:, None]
    low, high = radius, jnp.stack([params.arena_width, params.arena_height]).astype(jnp.float32) - radius
    pos, vel = state.obstacle_pos, state.obstacle_vel
    wall = jnp.where(vel > 0, high, low)
    safe_vel = jnp.where(vel == 0, 1.0, vel)
    bounce = jnp.where(vel == 0, jnp.inf, (wall - pos) / safe_vel)
    bounce = jnp.clip(bounce, 0.0, params.dt)  # (N, 2): per axis
    knot_time = jnp.stack([jnp.zeros_like(bounce[:, 0]), bounce.min(-1), bounce.max(-1),
                           jnp.full_like(bounce[:, 0], params.dt)])
    unfolded = pos[None] + vel[None] * knot_time[..., None]
    knot_pos, _ = fold_into(unfolded, low[None], high[None])
    _, sign = fold_into(pos + vel * params.dt, low, high)
    return ObstacleMotion(knot_time, knot_pos, vel * sign)


def obstacle_hits(robot_pos: jax.Array, robot_vel: jax.Array, motion: ObstacleMotion,
                  state: EnvState, params: EnvParams) -> jax.Array:
    """Which active obstacles (N,) the robot's disk touches at any time during the step."""
    robot_at_knots = robot_pos + robot_vel * motion.knot_time[..., None]  # (S + 1, N, 2)
    relative = motion.knot_pos - robot_at_knots
    closest = min_distance_linear(relative[:-1], relative[1:]).min(0)
    return state.obstacle_active & (closest <= params.robot_radius + state.obstacle_radius)


def wall_hit(robot_end: jax.Array, params: EnvParams) -> jax.Array:
    """Whether the robot's disk touches the arena's edge at the end of a straight move.

    The arena shrunk by the robot's radius is convex and the move starts inside it, so
    checking the end point checks the whole move.
    """
    high = jnp.stack([params.arena_width, params.arena_height])
    return jnp.any((robot_end <= params.robot_radius) | (robot_end >= high - params.robot_radius))


def transition(key: jax.Array, state: EnvState, action: jax.Array, params: EnvParams,
               obstacle_motion: MotionFn = bouncing_motion) -> EnvState:
    """One step of the world: move everything, then flag collision and goal."""
    robot_vel = action_velocity(action, params)
    robot_end = state.robot_pos + robot_vel * params.dt
    motion = obstacle_motion(key, state, params)
    collided = jnp.any(obstacle_hits(state.robot_pos, robot_vel, motion, state, params)) | wall_hit(robot_end, params)
    reached = ~collided & (point_segment_distance(state.goal, state.robot_pos, robot_end) <= params.goal_radius)
    return state.replace(
        robot_pos=robot_end,
        robot_vel=robot_vel,
        obstacle_prev_pos=state.obstacle_pos,
        obstacle_pos=motion.knot_pos[-1],
        obstacle_vel=motion.velocity,
        time=state.time + 1,
        collided=collided,
        reached_goal=reached,
    )


def clearance(state: EnvState, params: EnvParams) -> jax.Array:
    """Edge-to-edge distance from the robot's disk to the nearest active obstacle's; inf if none."""
    gaps = jnp.linalg.norm(state.obstacle_pos - state.robot_pos, axis=-1) - state.obstacle_radius - params.robot_radius
    return jnp.min(jnp.where(state.obstacle_active, gaps, jnp.inf), initial=jnp.inf)
