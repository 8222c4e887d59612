"""Classical local planners on the DQN's action set, for comparison.

Each planner is a pure `(key, state, params) -> action` over one world; `planner_policy`
batches one for `jaxplan.evaluation.rollouts.rollout` on the true world state (positions and
velocities of everything, which the DQN never sees). Where sensing is noisy,
`tracked_planner_policy` runs it on what a tracker (`jaxplan.evaluation.perception`) makes of the
detector's reports instead, never on the truth. The factories' arguments
may be traced arrays, so one compiled rollout serves a whole tuning grid
(`studies.planners.tune_planners`); `PLANNERS` holds the values tuned on the validation split.
"""

from __future__ import annotations

from collections.abc import Callable

import jax
import jax.numpy as jnp

from jaxplan.evaluation import perception
from jaxplan.evaluation.rollouts import RecurrentPolicy
from jaxplan.world import dynamics
from jaxplan.world.geometry import min_distance_linear, polyline_distance
from jaxplan.world.params import EnvParams
from jaxplan.world.state import EnvState

Planner = Callable[[jax.Array, EnvState, EnvParams], jax.Array]


def lookahead_point(state: EnvState, distance: float) -> jax.Array:
    """The point `distance` m further along the reference than the robot's closest point on it."""
    start, end = state.path[:-1], state.path[1:]
    along = end - start
    length = jnp.linalg.norm(along, axis=-1)
    t = jnp.clip(jnp.sum((state.robot_pos - start) * along, -1) / jnp.maximum(length**2, 1e-12), 0.0, 1.0)
    gap = jnp.linalg.norm(start + t[:, None] * along - state.robot_pos, axis=-1)
    nearest = jnp.argmin(gap)
    before = jnp.concatenate([jnp.zeros(1), jnp.cumsum(length)])
    target = before[nearest] + t[nearest] * length[nearest] + distance
    segment = jnp.clip(jnp.searchsorted(before, target, side="right") - 1, 0, length.shape[0] - 1)
    fraction = jnp.clip((target - before[segment]) / jnp.maximum(length[segment], 1e-12), 0.0, 1.0)
    return start[segment] + fraction * along[segment]


def best_aligned(direction: jax.Array, params: EnvParams) -> jax.Array:
    """The full-speed action whose heading is closest to `direction`; stop if it is zero."""
    velocities = jnp.asarray(dynamics.action_directions(params))
    score = velocities @ direction
    return jnp.where(jnp.linalg.norm(direction) < 1e-6, 0, jnp.argmax(score)).astype(jnp.int32)


def reference_follower(key: jax.Array, state: EnvState, params: EnvParams, lookahead: float = 1.0) -> jax.Array:
    """Steer to a point 1 m ahead on the reference; no avoidance at all."""
    return best_aligned(lookahead_point(state, lookahead) - state.robot_pos, params)


def make_potential_field(attraction: float = 1.0, repulsion: float = 0.5, influence: float = 1.5,
                         vortex: float = 0.0, lookahead: float = 1.0) -> Planner:
    """Khatib's artificial potential field toward a look-ahead point on the reference.

    Repulsion k (1/d - 1/d0) / d^2 from each obstacle within d0 = `influence` m (d edge
    to edge); `vortex` > 0 adds that share of the repulsion turned 90 degrees, which
    breaks the symmetry of a head-on encounter.
    """

    def planner(key: jax.Array, state: EnvState, params: EnvParams) -> jax.Array:
        to_target = lookahead_point(state, lookahead) - state.robot_pos
        force = attraction * to_target / jnp.maximum(jnp.linalg.norm(to_target), 1e-6)
        away = state.robot_pos - state.obstacle_pos
        centre_distance = jnp.linalg.norm(away, axis=-1)
        d = jnp.maximum(centre_distance - state.obstacle_radius - params.robot_radius, 1e-3)
        magnitude = jnp.where(state.obstacle_active & (d < influence),
                              repulsion * (1 / d - 1 / influence) / d**2, 0.0)
        push = magnitude[:, None] * away / jnp.maximum(centre_distance, 1e-6)[:, None]
        swirl = jnp.stack([-push[:, 1], push[:, 0]], -1)
        force = force + jnp.sum(push + vortex * swirl, 0)
        return best_aligned(force, params)

    return planner


def time_to_collision(state: EnvState, velocity: jax.Array, params: EnvParams, horizon: float) -> jax.Array:
    """Seconds until the robot at `velocity` touches an obstacle (constant velocities) within `horizon`,
    or the edge within the next step; inf if neither. The edge is looked at one step ahead only: the
    goal may lie closer to a wall than a horizon's travel."""
    relative = state.obstacle_pos - state.robot_pos
    closing = state.obstacle_vel - velocity
    reach = state.obstacle_radius + params.robot_radius
    # |relative + closing t| = reach: a t^2 + b t + c = 0.
    a = jnp.sum(closing**2, -1)
    b = 2 * jnp.sum(relative * closing, -1)
    c = jnp.sum(relative**2, -1) - reach**2
    disc = b**2 - 4 * a * c
    first = (-b - jnp.sqrt(jnp.maximum(disc, 0.0))) / jnp.maximum(2 * a, 1e-9)
    hit = state.obstacle_active & (disc >= 0) & (first >= 0) & (a > 1e-9)
    hit_time = jnp.where(state.obstacle_active & (c <= 0), 0.0, jnp.where(hit, first, jnp.inf))
    high = jnp.stack([params.arena_width, params.arena_height]) - params.robot_radius
    wall = jnp.where(velocity > 0, (high - state.robot_pos) / jnp.maximum(velocity, 1e-9),
                     jnp.where(velocity < 0, (params.robot_radius - state.robot_pos) / jnp.minimum(velocity, -1e-9),
                               jnp.inf))
    obstacle = jnp.min(hit_time, initial=jnp.inf)
    wall = jnp.min(wall)
    return jnp.minimum(jnp.where(obstacle <= horizon, obstacle, jnp.inf),
                       jnp.where(wall <= params.dt, wall, jnp.inf))


def make_velocity_obstacle(horizon: float = 2.0, lookahead: float = 1.0) -> Planner:
    """Velocity obstacles with full responsibility: among the actions that stay clear of every
    obstacle (at its current velocity) and the edge for `horizon` s, the one closest to the
    preferred velocity (full speed toward the look-ahead point); if none is clear, the one
    that collides latest."""

    def planner(key: jax.Array, state: EnvState, params: EnvParams) -> jax.Array:
        velocities = jnp.asarray(dynamics.action_directions(params)) * params.robot_speed
        to_target = lookahead_point(state, lookahead) - state.robot_pos
        preferred = params.robot_speed * to_target / jnp.maximum(jnp.linalg.norm(to_target), 1e-6)
        ttc = jax.vmap(lambda v: time_to_collision(state, v, params, horizon))(velocities)
        cost = jnp.linalg.norm(velocities - preferred, axis=-1)
        clear = jnp.isinf(ttc)
        return jnp.where(jnp.any(clear), jnp.argmin(jnp.where(clear, cost, jnp.inf)),
                         jnp.argmax(ttc - 1e-3 * cost)).astype(jnp.int32)

    return planner


def make_dynamic_window(horizon: float = 1.5, heading_weight: float = 1.0, clearance_weight: float = 1.0,
                        path_weight: float = 0.5, clearance_cap: float = 1.0, lookahead: float = 1.0) -> Planner:
    """A discrete dynamic window: score every action held for `horizon` s and take the best admissible one.

    The holonomic robot can switch to any action in one step, so the window is the whole
    action set. Admissible: no contact within the horizon (as velocity obstacles).
    Score = heading_weight * cos(angle to the look-ahead point)
          + clearance_weight * min(clearance over the horizon, clearance_cap) / clearance_cap
          - path_weight * distance from the reference where the move ends (m),
    the move ending at the horizon or at the goal, whichever comes first, so that the
    path's end does not push the robot away from its goal.
    """

    def planner(key: jax.Array, state: EnvState, params: EnvParams) -> jax.Array:
        velocities = jnp.asarray(dynamics.action_directions(params)) * params.robot_speed
        to_target = lookahead_point(state, lookahead) - state.robot_pos
        unit = to_target / jnp.maximum(jnp.linalg.norm(to_target), 1e-6)
        heading = velocities @ unit / jnp.maximum(params.robot_speed, 1e-6)
        ttc = jax.vmap(lambda v: time_to_collision(state, v, params, horizon))(velocities)
        relative_start = state.obstacle_pos - state.robot_pos  # (N, 2)
        relative_end = relative_start[None] + (state.obstacle_vel[None] - velocities[:, None]) * horizon
        gap = min_distance_linear(relative_start[None], relative_end) - state.obstacle_radius - params.robot_radius
        clearance = jnp.min(jnp.where(state.obstacle_active, gap, jnp.inf), axis=-1, initial=jnp.inf)
        to_goal = jnp.linalg.norm(state.goal - state.robot_pos) / jnp.maximum(params.robot_speed, 1e-6)
        end = state.robot_pos + velocities * jnp.minimum(horizon, to_goal)
        off_path = jax.vmap(polyline_distance, in_axes=(0, None))(end, state.path)
        score = (heading_weight * heading + clearance_weight * jnp.minimum(clearance, clearance_cap) / clearance_cap
                 - path_weight * off_path)
        admissible = jnp.isinf(ttc)
        return jnp.where(jnp.any(admissible), jnp.argmax(jnp.where(admissible, score, -jnp.inf)),
                         jnp.argmax(ttc)).astype(jnp.int32)

    return planner


FACTORIES: dict[str, Callable[..., Planner]] = {
    "potential_field": make_potential_field,
    "vortex_field": make_potential_field,
    "velocity_obstacle": make_velocity_obstacle,
    "dynamic_window": make_dynamic_window,
}
"""The factory behind each tunable planner."""

TUNED: dict[str, dict[str, float]] = {
    "potential_field": dict(repulsion=0.1, influence=1.5, lookahead=3.0),
    "vortex_field": dict(repulsion=0.5, influence=7.0, lookahead=2.0, vortex=1.0),
    "velocity_obstacle": dict(horizon=4.0, lookahead=12.0),
    "dynamic_window": dict(horizon=10.0, clearance_weight=0.5, path_weight=0.0, lookahead=8.0),
}
"""Each planner's parameters as chosen by `python -m studies.planners.tune_planners` on the validation split."""

PLANNERS: dict[str, Planner] = {
    "reference_follower": reference_follower,
    **{name: FACTORIES[name](**values) for name, values in TUNED.items()},
}
"""Planners by name, with their tuned parameters."""

def planner_policy(planner: Planner, params: EnvParams):
    """A batched `(keys, obs, states) -> actions` policy for `rollouts.rollout`."""

    def policy(keys: jax.Array, obs: jax.Array, states: EnvState) -> jax.Array:
        return jax.vmap(planner, in_axes=(0, 0, None))(keys, states, params)

    return policy


def tracked_planner_policy(planner: Planner, params: EnvParams, tracker: perception.Tracker) -> RecurrentPolicy:
    """A batched policy that tracks the detector's reports and plans on the tracks (a RecurrentPolicy)."""
    plan = planner_policy(planner, params)
    return perception.tracked_policy(tracker, params, lambda keys, believed: plan(keys, None, believed))
