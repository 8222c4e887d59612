"""The ball world's per-task constants, validated when they are built."""

from __future__ import annotations

import dataclasses
from typing import Any

import jax
import numpy as np
from flax import struct

LAYERS = ("obstacles", "obstacles_prev", "obstacles_motion", "path", "goal", "outside")
"""What a sensor channel can draw; a channel spec joins layers with '+'."""

SENSOR_FIELDS = ("image_size", "pixel_size", "path_width_px", "motion_steps", "channels", "sensing_tracker",
                 "tracker_alpha", "tracker_beta", "tracker_gate", "tracker_confirm_hits", "tracker_max_misses")
"""The fields that make a learned policy's image (what it is drawn from, the tracker among them): part of the
policy, not of the task it is evaluated on."""


TRACKER_GAINS = {
    "alpha": (lambda v: (v > 0) & (v <= 1), "in (0, 1]"),
    "beta": (lambda v: (v >= 0) & (v <= 2), "in [0, 2]"),
    "gate": (lambda v: v > 0, "> 0 (m)"),
    "confirm_hits": (lambda v: v >= 1, ">= 1 (reports)"),
    "max_misses": (lambda v: v >= 0, ">= 0 (reports)"),
}
"""The alpha-beta tracker's gains, each with (check, allowed range): the world's tracker_* fields and
`jaxplan.evaluation.perception.make_alpha_beta` are validated from this one table."""


def traced(default: Any, help: str) -> Any:
    """A field that is a traced input (it may differ across a vmapped batch), with its help text and unit."""
    return struct.field(default=default, metadata={"help": help})


def static(default: Any, help: str) -> Any:
    """A field that sets shapes or the action set: part of the compiled program, not an input."""
    return struct.field(pytree_node=False, default=default, metadata={"help": help})


@struct.dataclass
class EnvParams:
    """Constants of one ball-world task; every field has a unit and a default.

    Fields marked static decide array shapes or the action set, so changing one
    recompiles. All others are traced and may differ across a vmapped batch.
    """

    # Arena: the rectangle [0, arena_width] x [0, arena_height].
    arena_width: float = traced(10.0, "m, the arena's extent along x")
    arena_height: float = traced(10.0, "m, the arena's extent along y")
    dt: float = traced(0.2, "s per environment step")
    max_steps: int = traced(200, "steps before an episode is truncated")

    # Robot: a holonomic disk; each action sets its velocity for one step.
    robot_radius: float = traced(0.3, "m, the robot disk's radius")
    robot_speed: float = traced(1.0, "m/s, full speed of the action set")
    action_speed_fractions: tuple[float, ...] = static((1.0,), "speeds of the action set, as fractions of robot_speed")
    num_headings: int = static(8, "headings per speed, evenly spaced")

    # Task: start and goal of the straight reference trajectory.
    start: tuple[float, float] = traced((1.0, 1.0), "m, (x, y) where the reference starts")
    goal: tuple[float, float] = traced((9.0, 9.0), "m, (x, y) of the goal")
    position_noise: float = traced(0.3, "m, uniform jitter of start and goal in random scenarios")
    goal_radius: float = traced(0.4, "m, reached when the robot's centre comes this close")
    max_path_points: int = static(8, "polyline capacity of the reference")

    # Obstacles: a fixed number of slots, of which num_obstacles are active.
    max_obstacles: int = static(8, "obstacle slots (the state's static shape)")
    num_obstacles: int = traced(1, "active obstacles in random scenarios")
    obstacle_radius_min: float = traced(0.3, "m, smallest obstacle radius drawn")
    obstacle_radius_max: float = traced(0.5, "m, largest obstacle radius drawn")
    obstacle_speed_min: float = traced(0.4, "m/s, slowest obstacle speed drawn")
    obstacle_speed_max: float = traced(1.0, "m/s, fastest obstacle speed drawn")

    # Reward weights (see jaxplan.world.rewards); the total is clipped to [reward_min, reward_max].
    goal_reward: float = traced(10.0, "on reaching the goal")
    collision_reward: float = traced(-6.0, "on touching an obstacle or the arena's edge")
    progress_weight: float = traced(1.0, "per m of distance to the goal gained")
    deviation_weight: float = traced(0.5, "per m of distance from the reference, per s")
    time_weight: float = traced(0.1, "cost per s of the episode")
    proximity_weight: float = traced(0.0, "per m the nearest obstacle's edge comes inside proximity_distance of "
                                          "the robot's edge, per s (0: no such cost)")
    proximity_distance: float = traced(0.5, "m, the clearance below which proximity_weight is charged")
    # Training distributions (jaxplan.world.scenarios.mixture): how often the registered mixture draws its trap
    # and its crowds.
    mixture_trap_weight: float = traced(1.0, "draw weight of each of the mixture's trap components (trap, "
                                             "trap_escape) against 1 for every other component")
    mixture_crowd_weight: float = traced(1.0, "draw weight of each of the mixture's crowd components "
                                              "(circle_crossing, random) against 1 for every other component")
    reward_min: float = traced(-6.0, "lower clip of the step's total reward")
    reward_max: float = traced(10.0, "upper clip of the step's total reward")

    # Sensor: an egocentric image centred on the robot, axes aligned with the arena.
    image_size: int = static(80, "pixels per side")
    pixel_size: float = traced(0.1, "m per pixel")
    path_width_px: float = traced(1.5, "drawn width of the reference, pixels")
    motion_steps: float = traced(5.0, "steps ahead the obstacles_motion layer sweeps each report along its "
                                      "last displacement")
    channels: tuple[str, ...] = static(("obstacles+outside", "obstacles_prev+outside", "path+goal"),
                                       "one image channel per entry, each a '+'-joined union of LAYERS")

    # Sensing (jaxplan.world.sensing): what the detector reports; the image is drawn from it, while collisions,
    # rewards and metrics read the truth. All zero: perfect perception, as before these fields existed.
    sensing_position_noise: float = traced(0.0, "m, standard deviation of a reported obstacle position, per axis")
    sensing_miss_probability: float = traced(0.0, "chance in [0, 1) that an obstacle goes unreported in a step")
    sensing_false_positive_rate: float = traced(0.0, "chance in [0, 1] that an empty obstacle slot reports a "
                                                     "phantom disk in the sensor window in a step")
    sensing_latency: int = traced(0, "steps from a position to its report, at most max_sensing_latency")
    sensing_pose_noise: float = traced(0.0, "m, standard deviation of the robot's own position estimate, per axis")
    sensing_randomise: float = traced(0.0, "1: each episode draws its sensing levels uniformly below the values "
                                           "above (latency among 0..sensing_latency); 0: they are used as given")
    max_sensing_latency: int = static(0, "steps of position history kept for sensing_latency (the state's shape)")
    # The robot's tracker (jaxplan.world.tracker), run over the reports in every step. With sensing_tracker 1 the
    # image is drawn from its confirmed tracks instead of the raw reports: a policy trains on the tracks.
    sensing_tracker: float = traced(0.0, "1: the image is drawn from the tracker's confirmed tracks, predicted over "
                                         "the latency; 0: from the detector's reports")
    tracker_alpha: float = traced(0.5, "share in (0, 1] of a report's residual the tracker adds to its position")
    tracker_beta: float = traced(0.1, "share in [0, 2] of a report's residual, per dt, added to its velocity")
    tracker_gate: float = traced(1.0, "m, a report farther than this from its track's prediction restarts it")
    tracker_confirm_hits: int = traced(2, "reports before a track is believed (drawn), >= 1")
    tracker_max_misses: int = traced(5, "reports missed in a row after which a track is dropped, >= 0")

    @property
    def num_actions(self) -> int:
        return 1 + len(self.action_speed_fractions) * self.num_headings

    @property
    def max_steps_in_episode(self) -> int:
        """gymnax's name for max_steps (rejax and gymnax's evaluators read it)."""
        return self.max_steps

    def __post_init__(self) -> None:
        _validate(self)


STATIC_FIELDS = frozenset(name for name, field in EnvParams.__dataclass_fields__.items()
                          if not field.metadata.get("pytree_node", True))
"""EnvParams fields that set shapes or the action set: changing one recompiles."""


def _concrete(value: Any) -> np.ndarray | None:
    """A numpy view of `value`, or None while tracing (tracers cannot be checked)."""
    if isinstance(value, jax.core.Tracer):
        return None
    if isinstance(value, tuple | list) and any(isinstance(v, jax.core.Tracer) for v in value):
        return None
    if isinstance(value, (bool, int, float, tuple, list, np.ndarray, np.generic, jax.Array)):
        array = np.asarray(value)
        return array if array.dtype.kind in "biuf" else None
    return None


def _check(params: EnvParams, name: str, ok: Any, allowed: str) -> None:
    value = _concrete(getattr(params, name))
    if value is not None and not np.all(ok(value)):
        raise ValueError(f"EnvParams.{name} must be {allowed}, got {getattr(params, name)!r}")


def _is_number(value: Any) -> bool:
    """A real number (or an array of them, or a value being traced): not a string, None, complex or object."""
    if isinstance(value, jax.core.Tracer):
        return True
    if isinstance(value, bool | int | float | np.integer | np.floating | np.bool_):
        return True
    # Arrays, and what JAX puts in a pytree's leaves while it compiles (shapes and dtypes, e.g. ShapeDtypeStruct).
    dtype = getattr(value, "dtype", None)
    return dtype is not None and not isinstance(value, str) and np.dtype(dtype).kind in "biuf"


def _validate(params: EnvParams) -> None:
    """Raise ValueError naming the field for any value outside its range. Values being traced (params
    built inside jit) cannot be checked here: build params outside jit, or pass them in as arguments."""
    for field in dataclasses.fields(EnvParams):  # a number where a number belongs, before any range
        value = getattr(params, field.name)
        if isinstance(field.default, bool | int | float) and not _is_number(value):
            raise ValueError(f"EnvParams.{field.name} must be a real number, got {value!r}")
    positive = lambda v: np.isfinite(v) & (v > 0)  # noqa: E731
    for field in dataclasses.fields(EnvParams):
        if field.metadata.get("pytree_node", True):  # every traced number: NaN or inf is never a setting
            _check(params, field.name, np.isfinite, f"finite ({field.metadata.get('help', '')})")
    for name in ("max_steps", "num_obstacles", "sensing_latency", "tracker_confirm_hits", "tracker_max_misses"):
        _check(params, name, lambda v: v == np.floor(v), "a whole number")
    for name, unit in (
        ("arena_width", "m"), ("arena_height", "m"), ("dt", "s"), ("robot_radius", "m"),
        ("goal_radius", "m"), ("obstacle_radius_min", "m"), ("pixel_size", "m per pixel"),
        ("path_width_px", "pixels"),
    ):
        _check(params, name, positive, f"finite and > 0 ({unit})")
    _check(params, "max_steps", lambda v: v >= 1, ">= 1")
    _check(params, "robot_speed", lambda v: v >= 0, ">= 0 (m/s)")
    # Jitter or sensing error past the arena's size means nothing, and near float32's range a path's length
    # overflows to a NaN reward (the fuzz test found position_noise=1e30).
    width, height = _concrete(params.arena_width), _concrete(params.arena_height)
    if width is None or height is None:
        within, bound = (lambda v: v >= 0), ">= 0 (m)"
    else:
        arena = np.minimum(width, height)
        within, bound = (lambda v: (v >= 0) & (v <= arena)), f"in [0, {np.min(arena):g}] (m, the arena's smaller side)"
    _check(params, "position_noise", within, bound)
    _check(params, "obstacle_speed_min", lambda v: v >= 0, ">= 0 (m/s)")
    _check(params, "motion_steps", lambda v: v >= 0, ">= 0 (steps)")
    _check(params, "proximity_weight", lambda v: v >= 0, ">= 0 (per m per s)")
    _check(params, "proximity_distance", lambda v: v >= 0, ">= 0 (m)")
    _check(params, "mixture_trap_weight", lambda v: v >= 0, ">= 0 (a relative draw weight)")
    _check(params, "mixture_crowd_weight", lambda v: v >= 0, ">= 0 (a relative draw weight)")
    _check(params, "sensing_position_noise", within, bound)
    _check(params, "sensing_pose_noise", within, bound)
    _check(params, "sensing_miss_probability", lambda v: (v >= 0) & (v < 1), "in [0, 1)")
    _check(params, "sensing_false_positive_rate", lambda v: (v >= 0) & (v <= 1), "in [0, 1]")
    _check(params, "sensing_randomise", lambda v: (v == 0) | (v == 1), "0 or 1")
    _check(params, "sensing_tracker", lambda v: (v == 0) | (v == 1), "0 or 1")
    for name, (ok, allowed) in TRACKER_GAINS.items():
        _check(params, f"tracker_{name}", ok, allowed)
    if params.max_sensing_latency < 0:
        raise ValueError(f"EnvParams.max_sensing_latency must be >= 0, got {params.max_sensing_latency}")
    _check(params, "sensing_latency", lambda v: (v >= 0) & (v <= params.max_sensing_latency),
           f"in [0, max_sensing_latency={params.max_sensing_latency}] steps (raise max_sensing_latency for more)")

    for low, high in (("obstacle_radius_min", "obstacle_radius_max"),
                      ("obstacle_speed_min", "obstacle_speed_max"),
                      ("reward_min", "reward_max")):
        low_value = _concrete(getattr(params, low))
        high_value = _concrete(getattr(params, high))
        if low_value is not None and high_value is not None and np.any(high_value < low_value):
            raise ValueError(f"EnvParams.{high} must be >= {low} ({low_value}), got {high_value}")

    if params.max_obstacles < 0:
        raise ValueError(f"EnvParams.max_obstacles must be >= 0, got {params.max_obstacles}")
    _check(params, "num_obstacles", lambda v: (v >= 0) & (v <= params.max_obstacles),
           f"in [0, max_obstacles={params.max_obstacles}]")
    if params.max_path_points < 2:
        raise ValueError(f"EnvParams.max_path_points must be >= 2, got {params.max_path_points}")
    if params.num_headings < 1:
        raise ValueError(f"EnvParams.num_headings must be >= 1, got {params.num_headings}")
    if not params.action_speed_fractions or any(not 0 < f <= 1 for f in params.action_speed_fractions):
        raise ValueError("EnvParams.action_speed_fractions must be a non-empty tuple of values in (0, 1], "
                         f"got {params.action_speed_fractions!r}")
    if not 8 <= params.image_size <= 512:
        raise ValueError(f"EnvParams.image_size must be in [8, 512] pixels, got {params.image_size}")
    if not params.channels:
        raise ValueError("EnvParams.channels must name at least one channel")
    for spec in params.channels:
        unknown = [layer for layer in spec.split("+") if layer not in LAYERS]
        if unknown:
            raise ValueError(f"EnvParams.channels entry {spec!r} names unknown layers {unknown}; allowed: {LAYERS}")

    arena = [_concrete(params.arena_width), _concrete(params.arena_height)]
    radius = _concrete(params.robot_radius)
    if radius is not None and all(a is not None for a in arena):
        if np.any(np.minimum(*arena) <= 2 * radius):
            raise ValueError(f"EnvParams.robot_radius must be < half the arena's shorter side, got {radius}")
    if radius is not None and all(a is not None for a in arena):
        for name in ("start", "goal"):
            point = getattr(params, name)
            if isinstance(point, tuple | list) and point and all(np.ndim(_concrete(v)) >= 1 for v in point):
                point = np.stack([_concrete(v) for v in point], -1)  # a batch of params (a sweep's): x's and y's
            point = _concrete(point)
            edge = np.asarray(radius)[..., None]  # against both coordinates, per member of a batch
            if point is not None and (point.shape[-1:] != (2,) or np.any(point < edge) or
                                      np.any(point > np.stack(np.broadcast_arrays(*arena), -1) - edge)):
                raise ValueError(f"EnvParams.{name} must be an (x, y) inside the arena, at least robot_radius "
                                 f"({radius}) from its edges, got {getattr(params, name)!r}")
    pixel = _concrete(params.pixel_size)
    if pixel is not None and all(a is not None for a in arena):
        window = params.image_size * pixel
        limit = 2 * np.maximum(*arena)
        if np.any(window > limit):
            raise ValueError(
                f"EnvParams.pixel_size gives a sensor window of {np.max(window):.3g} m (image_size * pixel_size), "
                f"which must be at most twice the arena's longer side ({np.max(limit):.3g} m)")
    # Obstacles bounce at most once per axis and step (jaxplan.world.dynamics); faster ones would tunnel.
    dt, speed, r_max = (_concrete(params.dt), _concrete(params.obstacle_speed_max),
                        _concrete(params.obstacle_radius_max))
    if all(v is not None for v in (dt, speed, r_max, *arena)):
        room = np.minimum(*arena) - 2 * r_max
        if np.any(speed * dt >= room):
            raise ValueError(
                f"EnvParams.obstacle_speed_max * dt must be < the arena's shorter side minus an obstacle's "
                f"diameter ({np.min(room):.3g} m), got {np.max(speed * dt):.3g} m")
