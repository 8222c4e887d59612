"""The ball world's state: everything that changes from one step to the next."""

from __future__ import annotations

import jax
import jax.numpy as jnp
from flax import struct

from jaxplan.world.params import EnvParams


@struct.dataclass
class SensingLevels:
    """One episode's sensing noise (`jaxplan.world.sensing`): the params' values, or draws below them."""

    position_noise: jax.Array  # () float32, m, standard deviation of a reported obstacle position, per axis
    miss_probability: jax.Array  # () float32, chance that an obstacle is not reported in a step
    false_positive_rate: jax.Array  # () float32, chance that an empty slot reports a phantom in a step
    latency: jax.Array  # () int32, steps between a position and its report
    pose_noise: jax.Array  # () float32, m, standard deviation of the robot's own position estimate, per axis


@struct.dataclass
class Tracks:
    """One alpha-beta track per obstacle slot (`jaxplan.world.tracker`)."""

    pos: jax.Array  # (N, 2) float32, m, estimate at the report's time
    vel: jax.Array  # (N, 2) float32, m/s
    hits: jax.Array  # (N,) int32, reports so far; 0 means no track
    misses: jax.Array  # (N,) int32, reports missed in a row


def empty_tracks(count: int) -> Tracks:
    """No track in any of `count` slots."""
    return Tracks(pos=jnp.zeros((count, 2), jnp.float32), vel=jnp.zeros((count, 2), jnp.float32),
                  hits=jnp.zeros(count, jnp.int32), misses=jnp.zeros(count, jnp.int32))


@struct.dataclass
class SensingState:
    """How the robot's perception of this step differs from the truth (`jaxplan.world.sensing`).

    Kept as errors, not as perceived values: all zero (the default of `new_state`) means perfect
    perception, and a state edited with `replace` is still perceived as it is.
    """

    obstacle_offset: jax.Array  # (N, 2) float32, m: reported minus true position (noise and latency)
    missed: jax.Array  # (N,) bool: an active obstacle the detector did not report
    phantom: jax.Array  # (N,) bool: an empty slot the detector reported (at obstacle_pos + obstacle_offset)
    prev_obstacle_offset: jax.Array  # (N, 2) float32: the same one step earlier, against obstacle_prev_pos
    prev_missed: jax.Array  # (N,) bool
    prev_phantom: jax.Array  # (N,) bool
    robot_offset: jax.Array  # (2,) float32, m: the robot's position estimate minus its true position
    history: jax.Array  # (L, N, 2) float32: true obstacle positions of the L previous steps, newest first;
    # L = max(max_sensing_latency, 1)
    levels: SensingLevels
    tracks: Tracks  # the robot's tracker over the raw reports; what it perceives when EnvParams.sensing_tracker is 1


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
    component: jax.Array  # () int32, which of a mixture's components drew this episode (0 outside a mixture)
    sensing: SensingState  # what the robot perceives, as errors against the above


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
        component=jnp.zeros((), jnp.int32),
        sensing=exact_sensing(params, obstacle_pos),
    )


def exact_sensing(params: EnvParams, obstacle_pos: jax.Array) -> SensingState:
    """Perfect perception of obstacles at `obstacle_pos` (N, 2), with the params' nominal levels;
    `Environment.reset_env` replaces it with a draw of the episode's sensing."""
    count = obstacle_pos.shape[0]
    no_offset, no_flag = jnp.zeros((count, 2), jnp.float32), jnp.zeros(count, bool)
    levels = SensingLevels(
        position_noise=jnp.asarray(params.sensing_position_noise, jnp.float32),
        miss_probability=jnp.asarray(params.sensing_miss_probability, jnp.float32),
        false_positive_rate=jnp.asarray(params.sensing_false_positive_rate, jnp.float32),
        latency=jnp.asarray(params.sensing_latency, jnp.int32),
        pose_noise=jnp.asarray(params.sensing_pose_noise, jnp.float32))
    return SensingState(
        obstacle_offset=no_offset, missed=no_flag, phantom=no_flag, prev_obstacle_offset=no_offset,
        prev_missed=no_flag, prev_phantom=no_flag, robot_offset=jnp.zeros(2, jnp.float32),
        # At least one entry: orbax refuses to checkpoint a zero-size array (with latency 0 it is never read).
        history=jnp.broadcast_to(obstacle_pos, (max(params.max_sensing_latency, 1), count, 2)).astype(jnp.float32),
        levels=levels, tracks=empty_tracks(count))
