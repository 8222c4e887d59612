"""The detector: what the robot perceives of the world, drawn each step from the truth.

A report of an active obstacle is its position `sensing_latency` steps ago plus Gaussian
noise, or nothing with probability `sensing_miss_probability`; an empty slot reports a
phantom disk somewhere in the sensor window with probability `sensing_false_positive_rate`;
the robot's estimate of its own position carries `sensing_pose_noise`. Each step's draws are
independent: a detector, not a tracker. The robot's tracker (`jaxplan.world.tracker`) folds every
report into `EnvState.sensing.tracks`; with `sensing_tracker` 1 what the robot perceives, and the
image draws, is its confirmed tracks instead (each one step back along its filtered velocity as
the previous frame), so a policy trains and plays on what a planner reads.

The errors are kept in `EnvState.sensing`; `perceived_*` below turn them into what the robot
sees. The image sensor draws only those, while collisions, rewards and metrics read the true
state. With every level zero, the default, the perceived world is the true one to the bit.
Randomness comes from keys folded off the ones the world already uses, so turning sensing on
changes no episode's obstacles, starts or goals.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import NamedTuple

import jax
import jax.numpy as jnp

from jaxplan.world import tracker
from jaxplan.world.params import EnvParams
from jaxplan.world.state import EnvState, SensingLevels, SensingState, empty_tracks

SENSING_STREAM = 0x5E45  # folded into the world's keys for the detector's draws


def episode_levels(key: jax.Array, params: EnvParams) -> SensingLevels:
    """The params' levels, or, with `sensing_randomise` 1, one uniform draw below each."""
    keys = jax.random.split(key, 5)
    randomise = params.sensing_randomise > 0

    def level(k, value):
        value = jnp.asarray(value, jnp.float32)
        return jnp.where(randomise, jax.random.uniform(k) * value, value)

    latency = jnp.asarray(params.sensing_latency, jnp.int32)
    return SensingLevels(
        position_noise=level(keys[0], params.sensing_position_noise),
        miss_probability=level(keys[1], params.sensing_miss_probability),
        false_positive_rate=level(keys[2], params.sensing_false_positive_rate),
        latency=jnp.where(randomise, jax.random.randint(keys[3], (), 0, latency + 1), latency),
        pose_noise=level(keys[4], params.sensing_pose_noise))


def _report(key: jax.Array, state: EnvState, history: jax.Array, levels: SensingLevels, params: EnvParams):
    """This step's (obstacle offsets, missed, phantom, robot offset) for the true `state`."""
    key_noise, key_miss, key_phantom, key_where, key_pose = jax.random.split(key, 5)
    candidates = jnp.concatenate([state.obstacle_pos[None], history])  # (L + 1, N, 2), newest first
    source = candidates[jnp.clip(levels.latency, 0, history.shape[0])]
    reported = source + levels.position_noise * jax.random.normal(key_noise, source.shape)
    count = state.obstacle_active.shape[0]
    missed = state.obstacle_active & (jax.random.uniform(key_miss, (count,)) < levels.miss_probability)
    phantom = ~state.obstacle_active & (jax.random.uniform(key_phantom, (count,)) < levels.false_positive_rate)
    half_window = params.image_size * params.pixel_size / 2
    anywhere = state.robot_pos + jax.random.uniform(key_where, (count, 2), minval=-half_window, maxval=half_window)
    offset = jnp.where(phantom[:, None], anywhere, reported) - state.obstacle_pos
    robot_offset = levels.pose_noise * jax.random.normal(key_pose, (2,))
    return offset, missed, phantom, robot_offset


def reset(key: jax.Array, state: EnvState, params: EnvParams) -> EnvState:
    """A fresh state's sensing: the episode's levels and its first report (the previous frame is
    the same report, as the previous positions are the same positions)."""
    key_levels, key_report = jax.random.split(jax.random.fold_in(key, SENSING_STREAM))
    levels = episode_levels(key_levels, params)
    history = jnp.broadcast_to(state.obstacle_pos, state.sensing.history.shape)
    offset, missed, phantom, robot_offset = _report(key_report, state, history, levels, params)
    return _track(state.replace(sensing=SensingState(
        obstacle_offset=offset, missed=missed, phantom=phantom, prev_obstacle_offset=offset, prev_missed=missed,
        prev_phantom=phantom, robot_offset=robot_offset, history=history, levels=levels,
        tracks=empty_tracks(state.obstacle_pos.shape[0]))), params)


def step(key: jax.Array, before: EnvState, after: EnvState, params: EnvParams) -> EnvState:
    """`after`'s sensing, one step on from `before`'s: this step's report, the last one as the previous."""
    old = before.sensing
    history = jnp.concatenate([before.obstacle_pos[None], old.history])[:old.history.shape[0]]
    offset, missed, phantom, robot_offset = _report(jax.random.fold_in(key, SENSING_STREAM), after, history,
                                                    old.levels, params)
    return _track(after.replace(sensing=SensingState(
        obstacle_offset=offset, missed=missed, phantom=phantom, prev_obstacle_offset=old.obstacle_offset,
        prev_missed=old.missed, prev_phantom=old.phantom, robot_offset=robot_offset, history=history,
        levels=old.levels, tracks=old.tracks)), params)


def _track(state: EnvState, params: EnvParams) -> EnvState:
    """`state` (this step's raw reports, the tracks as they were) with the reports folded into the tracks and,
    with `sensing_tracker` 1, the confirmed tracks as what is perceived, in both frames."""
    raw = state.sensing
    tracks = tracker.update(raw.tracks, *perceived_obstacles(state), params.dt, params.tracker_alpha,
                            params.tracker_beta, params.tracker_gate, params.tracker_max_misses)
    pos, believed = tracker.believed(tracks, params.tracker_confirm_hits,
                                     raw.levels.latency.astype(jnp.float32) * params.dt)
    not_there, there_not = state.obstacle_active & ~believed, ~state.obstacle_active & believed
    tracked = raw.replace(obstacle_offset=pos - state.obstacle_pos, missed=not_there, phantom=there_not,
                          prev_obstacle_offset=pos - tracks.vel * params.dt - state.obstacle_prev_pos,
                          prev_missed=not_there, prev_phantom=there_not, tracks=tracks)
    use_tracks = params.sensing_tracker > 0
    return state.replace(sensing=jax.tree.map(lambda a, b: jnp.where(use_tracks, a, b), tracked,
                                              raw.replace(tracks=tracks)))


def perceived_robot_pos(state: EnvState) -> jax.Array:
    """Where the robot believes it is, (2,)."""
    return state.robot_pos + state.sensing.robot_offset


def perceived_obstacles(state: EnvState) -> tuple[jax.Array, jax.Array]:
    """This step's reports: positions (N, 2) and which slots hold one (N,) bool."""
    s = state.sensing
    return state.obstacle_pos + s.obstacle_offset, (state.obstacle_active & ~s.missed) | s.phantom


def perceived_prev_obstacles(state: EnvState) -> tuple[jax.Array, jax.Array]:
    """The previous step's reports, as `perceived_obstacles`."""
    s = state.sensing
    return state.obstacle_prev_pos + s.prev_obstacle_offset, (state.obstacle_active & ~s.prev_missed) | s.prev_phantom


class Detector(NamedTuple):
    """A perception model as an `Environment` part: `reset(key, state, params)` senses a fresh state,
    `step(key, before, after, params)` a stepped one; both return the state with its `sensing` set."""

    reset: Callable[[jax.Array, EnvState, EnvParams], EnvState]
    step: Callable[[jax.Array, EnvState, EnvState, EnvParams], EnvState]


NOISY_DETECTOR = Detector(reset=reset, step=step)
"""The model above; the default part of every `Environment`."""


LEVELS: dict[str, dict[str, float | int]] = {
    "none": {},
    "low": dict(sensing_position_noise=0.03, sensing_miss_probability=0.05),
    "medium": dict(sensing_position_noise=0.06, sensing_miss_probability=0.1, sensing_false_positive_rate=0.01,
                   sensing_latency=1, sensing_pose_noise=0.02),
    "high": dict(sensing_position_noise=0.12, sensing_miss_probability=0.2, sensing_false_positive_rate=0.02,
                 sensing_latency=2, sensing_pose_noise=0.05),
}
"""The comparison's noise levels as EnvParams overrides, fixed on 2026-12-16 before any policy was evaluated
under noise: a good lidar or depth-camera detector (low), a cheap one with a frame of latency (medium), a
poor one in clutter (high). Each level is used with max_sensing_latency=MAX_LATENCY."""
MAX_LATENCY = 2


TRACED_FIELDS = ("sensing_position_noise", "sensing_miss_probability", "sensing_false_positive_rate",
                 "sensing_latency", "sensing_pose_noise")
"""The EnvParams fields a level sets, all traced: one program runs every level (`stacked_levels`)."""


def stacked_levels(levels: list[str]) -> dict[str, jax.Array]:
    """The named levels' fields, each stacked to (len(levels),), for `params.replace(**one)` under vmap;
    the params must have max_sensing_latency=MAX_LATENCY."""
    for level in levels:
        level_overrides(level)
    return {name: jnp.asarray([LEVELS[level].get(name, 0) for level in levels],
                              jnp.int32 if name == "sensing_latency" else jnp.float32) for name in TRACED_FIELDS}


def level_overrides(level: str, randomise: bool = False) -> dict[str, float | int]:
    """EnvParams overrides for a named level; `randomise` draws each episode's levels below it."""
    if level not in LEVELS:
        raise ValueError(f"unknown sensing level {level!r}; allowed: {', '.join(LEVELS)}")
    return {**LEVELS[level], "max_sensing_latency": MAX_LATENCY, "sensing_randomise": float(randomise)}
