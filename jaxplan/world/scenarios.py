"""Scenario generators: `(key, params) -> EnvState`, kept apart from the dynamics.

Each places a robot, a goal, a straight reference trajectory and obstacles. None
starts in collision: each places its obstacles clear of the robot by construction,
and `_clear_of_robot` deactivates any obstacle that user params might still push
onto the robot (never triggered with the registered defaults; a test checks).
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from typing import Any

import jax
import jax.numpy as jnp
import numpy as np

from jaxplan.world.params import STATIC_FIELDS, EnvParams
from jaxplan.world.state import EnvState, new_state

ScenarioFn = Callable[[jax.Array, EnvParams], EnvState]

START_CLEARANCE = 0.5  # m of free space around the robot's disk at reset


def _rotate(vector: jax.Array, angle: jax.Array) -> jax.Array:
    cos, sin = jnp.cos(angle), jnp.sin(angle)
    return jnp.stack([cos * vector[..., 0] - sin * vector[..., 1], sin * vector[..., 0] + cos * vector[..., 1]], -1)


def _endpoints(key: jax.Array, params: EnvParams, noise: jax.Array | float | None = None):
    """Jittered start and goal, the path's length, unit direction and left normal."""
    noise = params.position_noise if noise is None else noise
    key_start, key_goal = jax.random.split(key)
    start = jnp.asarray(params.start, jnp.float32) + jax.random.uniform(key_start, (2,), minval=-1, maxval=1) * noise
    goal = jnp.asarray(params.goal, jnp.float32) + jax.random.uniform(key_goal, (2,), minval=-1, maxval=1) * noise
    length = jnp.linalg.norm(goal - start)
    unit = (goal - start) / jnp.maximum(length, 1e-6)
    normal = jnp.stack([-unit[1], unit[0]])
    return start, goal, length, unit, normal


def _uniform(key: jax.Array, shape: tuple[int, ...], low, high) -> jax.Array:
    return jax.random.uniform(key, shape, minval=low, maxval=high)


def _inside(pos: jax.Array, radius: jax.Array, params: EnvParams) -> jax.Array:
    """Clip obstacle centres (M, 2) so that their disks lie in the arena."""
    high = jnp.stack([params.arena_width, params.arena_height])
    return jnp.clip(pos, radius[:, None], high - radius[:, None])


def _slots(params: EnvParams, pos, vel, radius, active) -> tuple[jax.Array, ...]:
    """Pad M obstacles to params.max_obstacles inactive slots."""
    count = pos.shape[0]
    if count > params.max_obstacles:
        raise ValueError(f"this scenario places {count} obstacles but EnvParams.max_obstacles is "
                         f"{params.max_obstacles}; raise it to at least {count}")
    pad = params.max_obstacles - count
    return (jnp.pad(pos, ((0, pad), (0, 0))), jnp.pad(vel, ((0, pad), (0, 0))),
            jnp.pad(radius, (0, pad), constant_values=params.obstacle_radius_min),
            jnp.pad(jnp.asarray(active, bool), (0, pad)))


def _clear_of_robot(state: EnvState, params: EnvParams) -> EnvState:
    gap = jnp.linalg.norm(state.obstacle_pos - state.robot_pos, axis=-1) - state.obstacle_radius
    clear = gap > params.robot_radius + START_CLEARANCE
    return state.replace(obstacle_active=state.obstacle_active & clear)


def _finish(params: EnvParams, start, goal, pos, vel, radius, active) -> EnvState:
    pos, vel, radius, active = _slots(params, pos, vel, radius, active)
    state = new_state(params, start, goal, pos, vel, radius, active)
    return _clear_of_robot(state, params)


def _single(params: EnvParams) -> jax.Array:
    """The active flag of a one-obstacle scenario: off when num_obstacles is 0."""
    return jnp.arange(1) < params.num_obstacles


def _head_on(key: jax.Array, params: EnvParams, start, length, unit, normal):
    """One obstacle near the far end of the path, heading back along it, with noise."""
    key_s, key_off, key_angle, key_speed, key_radius = jax.random.split(key, 5)
    along = _uniform(key_s, (), 0.75, 0.9) * length
    offset = _uniform(key_off, (), -0.3, 0.3)
    heading = _rotate(-unit, _uniform(key_angle, (), -0.17, 0.17))  # +-10 degrees
    speed = _uniform(key_speed, (), params.obstacle_speed_min, params.obstacle_speed_max)
    radius = _uniform(key_radius, (1,), params.obstacle_radius_min, params.obstacle_radius_max)
    pos = _inside((start + along * unit + offset * normal)[None], radius, params)
    return pos, (speed * heading)[None], radius


def crossing(key: jax.Array, params: EnvParams) -> EnvState:
    """The paper's figure 4: start bottom-left, goal top-right, one ball coming head-on, with noise."""
    key_ends, key_obstacle = jax.random.split(key)
    start, goal, length, unit, normal = _endpoints(key_ends, params)
    pos, vel, radius = _head_on(key_obstacle, params, start, length, unit, normal)
    return _finish(params, start, goal, pos, vel, radius, _single(params))


def head_on_exact(key: jax.Array, params: EnvParams) -> EnvState:
    """Deterministic head-on: no noise, the ball exactly on the path at obstacle_speed_max."""
    return head_on_delayed(params, params.obstacle_speed_max, 0.0)


def head_on_delayed(params: EnvParams, speed: jax.Array | float, delay: jax.Array | float) -> EnvState:
    """`head_on_exact` with the ball at `speed` m/s setting off `delay` s after the robot.

    A ball that waits `delay` s at the head-on point and then moves is, from then on, exactly
    where one is that starts `speed * delay` m further up the line and never waits; the
    second is what this places, so the world keeps constant velocities. (Placements that
    would leave the arena are clipped; `jaxplan.evaluate`'s grid stays inside.)
    """
    start, goal, length, unit, normal = _endpoints(jax.random.key(0), params, noise=0.0)
    radius = jnp.full(1, (params.obstacle_radius_min + params.obstacle_radius_max) / 2, jnp.float32)
    pos = _inside((start + (0.8 * length + speed * delay) * unit)[None], radius, params)
    return _finish(params, start, goal, pos, (-speed * unit)[None], radius, _single(params))



def _exit_distance(point: jax.Array, direction: jax.Array, margin: jax.Array, params: EnvParams) -> jax.Array:
    """How far one can go from `point` along `direction` staying `margin` inside the arena."""
    high = jnp.stack([params.arena_width, params.arena_height]) - margin
    safe = jnp.where(jnp.abs(direction) < 1e-9, 1e-9, direction)
    to_wall = jnp.where(direction > 0, (high - point) / safe, (margin - point) / safe)
    return jnp.maximum(jnp.min(jnp.where(jnp.abs(direction) < 1e-9, jnp.inf, to_wall)), 0.0)


def crossing_angle(key: jax.Array, params: EnvParams) -> EnvState:
    """A ball crossing the path at 45, 90 or 135 degrees, timed to meet the robot there."""
    key_ends, key_angle, key_side, key_meet, key_speed, key_radius = jax.random.split(key, 6)
    start, goal, length, unit, normal = _endpoints(key_ends, params)
    angle = jnp.deg2rad(jax.random.choice(key_angle, jnp.array([45.0, 90.0, 135.0])))
    side = jnp.where(jax.random.bernoulli(key_side), 1.0, -1.0)
    heading = _rotate(unit, side * angle)
    meet = start + _uniform(key_meet, (), 0.4, 0.6) * length * unit
    meet_time = jnp.linalg.norm(meet - start) / jnp.maximum(params.robot_speed, 1e-6)
    radius = _uniform(key_radius, (1,), params.obstacle_radius_min, params.obstacle_radius_max)
    room = _exit_distance(meet, -heading, radius[0], params)
    speed = jnp.minimum(_uniform(key_speed, (), params.obstacle_speed_min, params.obstacle_speed_max),
                        room / jnp.maximum(meet_time, 1e-6))
    pos = (meet - heading * speed * meet_time)[None]
    return _finish(params, start, goal, pos, (speed * heading)[None], radius, _single(params))


def overtaking(key: jax.Array, params: EnvParams) -> EnvState:
    """A slow leader (0.2 to 0.4 m/s) on the path 2 to 3 m ahead, going the robot's way."""
    key_ends, key_ahead, key_speed, key_radius = jax.random.split(key, 4)
    start, goal, length, unit, normal = _endpoints(key_ends, params)
    radius = _uniform(key_radius, (1,), params.obstacle_radius_min, params.obstacle_radius_max)
    pos = _inside((start + _uniform(key_ahead, (), 2.0, 3.0) * unit)[None], radius, params)
    vel = (_uniform(key_speed, (), 0.2, 0.4) * unit)[None]
    return _finish(params, start, goal, pos, vel, radius, _single(params))


def circle_crossing(key: jax.Array, params: EnvParams) -> EnvState:
    """num_obstacles balls on a 4 m circle round the arena's centre, each heading for its antipode."""
    key_ends, key_phase, key_jitter, key_speed, key_radius = jax.random.split(key, 5)
    start, goal, *_ = _endpoints(key_ends, params)
    slots = params.max_obstacles
    index = jnp.arange(slots)
    count = jnp.maximum(params.num_obstacles, 1).astype(jnp.float32)
    angle = (_uniform(key_phase, (), 0, 2 * np.pi) + 2 * np.pi * index.astype(jnp.float32) / count
             + _uniform(key_jitter, (slots,), -0.2, 0.2))
    direction = jnp.stack([jnp.cos(angle), jnp.sin(angle)], -1)
    centre = jnp.stack([params.arena_width, params.arena_height]) / 2
    radius = _uniform(key_radius, (slots,), params.obstacle_radius_min, params.obstacle_radius_max)
    speed = _uniform(key_speed, (slots, 1), params.obstacle_speed_min, params.obstacle_speed_max)
    pos = _inside(centre + 4.0 * direction, radius, params)
    return _finish(params, start, goal, pos, -speed * direction, radius, index < params.num_obstacles)


def random_movers(key: jax.Array, params: EnvParams, candidates: int = 8) -> EnvState:
    """num_obstacles movers at uniform positions clear of the robot, uniform headings and speeds.

    Each position is the first of `candidates` uniform draws that keeps START_CLEARANCE
    plus one metre to the robot; if none does (vanishingly rare), the arena corner
    farthest from the robot.
    """
    key_ends, key_pos, key_heading, key_speed, key_radius = jax.random.split(key, 5)
    start, goal, *_ = _endpoints(key_ends, params)
    slots = params.max_obstacles
    radius = _uniform(key_radius, (slots,), params.obstacle_radius_min, params.obstacle_radius_max)
    high = jnp.stack([params.arena_width, params.arena_height])
    unit_draws = jax.random.uniform(key_pos, (candidates, slots, 2))
    draws = radius[:, None] + unit_draws * (high - 2 * radius[:, None])
    gap = jnp.linalg.norm(draws - start, axis=-1) - radius - params.robot_radius
    ok = gap > START_CLEARANCE + 1.0
    corner = jnp.where(start > high / 2, 0.0, high)
    fallback = _inside(jnp.broadcast_to(corner, (slots, 2)), radius, params)
    pos = jnp.where(ok.any(0)[:, None], draws[jnp.argmax(ok, 0), jnp.arange(slots)], fallback)
    heading = _uniform(key_heading, (slots,), 0, 2 * np.pi)
    speed = _uniform(key_speed, (slots, 1), params.obstacle_speed_min, params.obstacle_speed_max)
    vel = speed * jnp.stack([jnp.cos(heading), jnp.sin(heading)], -1)
    return _finish(params, start, goal, pos, vel, radius, jnp.arange(slots) < params.num_obstacles)


CLUTTER_BAND = 0.8  # m, largest lateral offset of a static disk's centre from the path


def clutter(key: jax.Array, params: EnvParams) -> EnvState:
    """num_obstacles - 1 static disks near the middle of the path, plus one head-on mover.

    The static disks' centres stay within CLUTTER_BAND of the path on its middle 40%, so
    a detour of about 2 m to either side is always free of them: a feasible gap.
    """
    key_ends, key_along, key_off, key_radius, key_mover = jax.random.split(key, 5)
    start, goal, length, unit, normal = _endpoints(key_ends, params)
    slots = params.max_obstacles
    statics = jnp.maximum(params.num_obstacles - 1, 0)
    index = jnp.arange(slots)
    spacing = 0.4 / jnp.maximum(statics - 1, 1).astype(jnp.float32)
    fraction = 0.3 + spacing * index.astype(jnp.float32) + _uniform(key_along, (slots,), -0.02, 0.02)
    offset = _uniform(key_off, (slots,), -CLUTTER_BAND, CLUTTER_BAND)
    radius = _uniform(key_radius, (slots,), params.obstacle_radius_min, params.obstacle_radius_max)
    pos = _inside(start + (fraction * length)[:, None] * unit + offset[:, None] * normal, radius, params)
    mover_pos, mover_vel, mover_radius = _head_on(key_mover, params, start, length, unit, normal)
    is_mover = index == statics
    pos = jnp.where(is_mover[:, None], mover_pos, pos)
    vel = jnp.where(is_mover[:, None], mover_vel, 0.0)
    radius = jnp.where(is_mover, mover_radius, radius)
    return _finish(params, start, goal, pos, vel, radius, index <= statics)


TRAP_DISK_RADIUS = 0.25  # m; neighbours at most 0.48 m apart overlap, leaving no gap at all
TRAP_BASE_DISKS, TRAP_ARM_DISKS = 9, 5  # disks across the U's base, and along each of its two arms
TRAP_DISKS = TRAP_BASE_DISKS + 2 * TRAP_ARM_DISKS
TRAP_HALF_WIDTH = (1.0, 1.8)  # m, half the width of the U's base (uniform per episode)
TRAP_DEPTH = (1.2, 2.4)  # m, length of its arms
TRAP_AT = (0.45, 0.65)  # where the base's centre lies, as a fraction of the reference's length
TRAP_OFFSET = 0.3  # m, largest shift of the U's axis across the reference
TRAP_TILT = np.deg2rad(25.0)  # largest angle between the U's axis and the reference
TRAP_MOUTH_MARGIN = 0.6  # m the straight reference keeps from the arms where it enters the mouth


def _trap_layout(half_width: jax.Array, depth: jax.Array) -> jax.Array:
    """(TRAP_DISKS, 2) disk centres in (along, across) coordinates of the U, open toward -along.

    The base's TRAP_BASE_DISKS span [-half_width, half_width] at along 0; each arm's
    TRAP_ARM_DISKS run back to along -depth. With the ranges above, neighbours are at most
    0.45 m (base) and 0.48 m (arms) apart, under a disk's diameter: the wall has no gap.
    """
    across = jnp.linspace(-1.0, 1.0, TRAP_BASE_DISKS) * half_width
    base = jnp.stack([jnp.zeros(TRAP_BASE_DISKS), across], -1)
    back = -depth * jnp.arange(1, TRAP_ARM_DISKS + 1, dtype=jnp.float32) / TRAP_ARM_DISKS
    arms = [jnp.stack([back, jnp.full(TRAP_ARM_DISKS, side * half_width)], -1) for side in (-1.0, 1.0)]
    return jnp.concatenate([base, *arms])


def _trap(key: jax.Array, params: EnvParams) -> tuple[EnvState, jax.Array]:
    """The trap's state and how far along the reference its base's centre lies (m)."""
    key_ends, key_width, key_depth, key_at, key_offset, key_tilt = jax.random.split(key, 6)
    start, goal, length, unit, normal = _endpoints(key_ends, params)
    half_width = _uniform(key_width, (), *TRAP_HALF_WIDTH)
    depth = _uniform(key_depth, (), *TRAP_DEPTH)
    along = _uniform(key_at, (), *TRAP_AT) * length
    offset = _uniform(key_offset, (), -TRAP_OFFSET, TRAP_OFFSET)
    # Tilted by at most this, the straight reference still enters through the mouth and meets the base:
    # it drifts |offset| + depth * tan(tilt) across the U's axis between base and mouth.
    room = jnp.maximum(half_width - jnp.abs(offset) - TRAP_MOUTH_MARGIN, 0.0) / depth
    tilt = _uniform(key_tilt, (), -1.0, 1.0) * jnp.minimum(TRAP_TILT, jnp.arctan(room))
    axis = _rotate(unit, tilt)
    axis_normal = jnp.stack([-axis[1], axis[0]])
    layout = _trap_layout(half_width, depth)
    centre = start + along * unit + offset * normal
    pos = centre + layout[:, 0:1] * axis + layout[:, 1:2] * axis_normal
    radius = jnp.full(TRAP_DISKS, TRAP_DISK_RADIUS)
    state = _finish(params, start, goal, pos, jnp.zeros_like(pos), radius, jnp.ones(TRAP_DISKS, bool))
    return state, along


def trap(key: jax.Array, params: EnvParams) -> EnvState:
    """A U-shaped wall of static disks across the reference, open toward the robot.

    Straight attraction to the goal leads into the U: the local minimum of potential fields.
    Every episode draws its own U: the base's half-width (TRAP_HALF_WIDTH), the arms' length
    (TRAP_DEPTH), where it stands along the reference (TRAP_AT) and across it (TRAP_OFFSET),
    and its tilt (up to TRAP_TILT, less where the reference would then miss the mouth).
    """
    return _trap(key, params)[0]


def mixture(components: Sequence[tuple[ScenarioFn, Mapping[str, Any]]],
            weights: Sequence[float] | None = None, trap: Sequence[bool] | None = None,
            crowd: Sequence[bool] | None = None) -> ScenarioFn:
    """A scenario that draws one of `components` per episode, each with its own params overrides.

    Each component is `(scenario, overrides)`; the overrides may change traced EnvParams
    fields only (num_obstacles, position_noise, ...), since every episode of the mixture
    shares the static shapes (max_obstacles, image_size) of the params it is called with.
    `weights` (default uniform) are relative draw probabilities; the components flagged in
    `trap` have theirs multiplied by `params.mixture_trap_weight`, those flagged in `crowd` by
    `params.mixture_crowd_weight` (both traced, so a sweep can vary them in one program). At
    weights of 1 the draws are exactly the unflagged mixture's.
    """
    if not components:
        raise ValueError("mixture needs at least one component")
    for scenario, overrides in components:
        fixed = sorted(set(overrides) & STATIC_FIELDS)
        if fixed:
            raise ValueError(f"mixture component {getattr(scenario, '__name__', scenario)!r} overrides static "
                             f"EnvParams field(s) {fixed}; set them on the mixture's params instead")
    if weights is None:
        weights = [1.0] * len(components)
    if len(weights) != len(components) or any(not w >= 0 for w in weights) or sum(weights) <= 0:
        raise ValueError(f"mixture weights must be {len(components)} non-negative numbers with a positive sum, "
                         f"got {weights!r}")
    probabilities = np.asarray(weights, np.float32) / np.sum(weights)

    def flags(given, kind):
        flagged = np.zeros(len(components), bool) if given is None else np.asarray(given, bool)
        if flagged.shape != (len(components),):
            raise ValueError(f"mixture {kind} flags must be {len(components)} booleans, got {given!r}")
        return flagged

    trapped, crowded = flags(trap, "trap"), flags(crowd, "crowd")

    def scenario(key: jax.Array, params: EnvParams) -> EnvState:
        key_pick, key_world = jax.random.split(key)
        boosted = (jnp.asarray(weights, jnp.float32) * jnp.where(trapped, params.mixture_trap_weight, 1.0)
                   * jnp.where(crowded, params.mixture_crowd_weight, 1.0))
        # The registered weights as they always were where both weights are 1, so every earlier run draws alike.
        unweighted = (params.mixture_trap_weight == 1.0) & (params.mixture_crowd_weight == 1.0)
        p = jnp.where(unweighted, jnp.asarray(probabilities), boosted / jnp.sum(boosted))
        index = jax.random.choice(key_pick, len(components), p=p)
        # Every component drawn, one picked: under vmap (one draw per env) a switch would do the same, and a
        # select, unlike a switch, lets the components differ in what varies across devices under shard_map.
        states = [fn(key_world, params.replace(**overrides)) for fn, overrides in components]
        picked = jax.tree.map(lambda *leaves: jax.lax.select_n(index, *leaves), *states)
        return picked.replace(component=index.astype(jnp.int32))  # per-component training curves read it

    return scenario


def trap_escape(key: jax.Array, params: EnvParams) -> EnvState:
    """The trap with the robot started anywhere within 3 m of its path, short of the U's base: a
    training aid (exploring starts), not a test scenario.

    From the trap's own start, epsilon-greedy play almost never finds the way round the U, so a
    learner never sees that the way exists; started beside or past the U's arms it does, and the
    values learnt there carry back to the real start. The reference stays the trap's.
    """
    key_trap, key_along, key_across = jax.random.split(key, 3)
    state, base_along = _trap(key_trap, params)
    start, goal = state.path[0], state.goal
    unit = (goal - start) / jnp.maximum(jnp.linalg.norm(goal - start), 1e-6)
    normal = jnp.stack([-unit[1], unit[0]])
    along = _uniform(key_along, (), 0.0, base_along)
    across = _uniform(key_across, (), -3.0, 3.0)
    high = jnp.stack([params.arena_width, params.arena_height])
    margin = params.robot_radius + START_CLEARANCE
    robot = jnp.clip(start + along * unit + across * normal, margin, high - margin)
    gap = jnp.linalg.norm(state.obstacle_pos - robot, axis=-1) - state.obstacle_radius - params.robot_radius
    robot = jnp.where(jnp.all(gap > START_CLEARANCE), robot, start)  # on a disk: the trap's own start
    return state.replace(robot_pos=robot)
