"""An alpha-beta tracker per obstacle slot: what a classical planner reads when sensing is noisy.

The detector (`jaxplan.world.sensing`) reports positions only, noisy, sometimes late, sometimes
missing, sometimes phantom. A robot's planner would not read those raw: it tracks each
obstacle with a constant-velocity filter and plans on the estimates. Each slot is one track
(association by slot, as a detector with identities gives it). Per report:

- no track yet, or the report lies more than `gate` m from the prediction: start one there,
  velocity zero;
- the second report of a track: velocity from the two fixes;
- later reports: predict with the velocity, correct by `alpha` of the residual in position
  and `beta / dt` of it in velocity;
- no report: coast on the prediction; after `max_misses` reports missed in a row, drop.

A track is believed (planned around) once it has `confirm_hits` reports, which keeps one-off
phantoms out. Its position is predicted forward over the sensor's latency, which the robot
knows. `believed_state` is the true state with the robot's own estimate of its position and
the tracks in place of the obstacles: the planners of `jaxplan.evaluation.planners` run on it unchanged.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import NamedTuple

import jax
import jax.numpy as jnp
from flax import struct

from jaxplan.evaluation.rollouts import RecurrentPolicy
from jaxplan.world import sensing
from jaxplan.world.params import EnvParams
from jaxplan.world.state import EnvState


@struct.dataclass
class Tracks:
    """One track per obstacle slot."""

    pos: jax.Array  # (N, 2) float32, m, estimate at the report's time
    vel: jax.Array  # (N, 2) float32, m/s
    hits: jax.Array  # (N,) int32, reports so far; 0 means no track
    misses: jax.Array  # (N,) int32, reports missed in a row


class Tracker(NamedTuple):
    """`init(count)` gives empty tracks; `update(tracks, state, params)` folds in the state's report."""

    init: Callable[[int], Tracks]
    update: Callable[[Tracks, EnvState, EnvParams], Tracks]
    confirm_hits: int | jax.Array


DEFAULT_GAINS = dict(alpha=0.5, beta=0.1, gate=1.0, confirm_hits=2)
"""`make_alpha_beta`'s defaults: a first guess, used where no gains were tuned."""


def make_alpha_beta(alpha: float = 0.5, beta: float = 0.1, gate: float = 1.0, max_misses: int = 5,
                    confirm_hits: int = 2) -> Tracker:
    """The tracker of the module docstring. Arguments may be traced (a tuning grid vmaps over them)."""
    for name, value, ok, allowed in (("alpha", alpha, lambda v: 0 < v <= 1, "in (0, 1]"),
                                     ("beta", beta, lambda v: 0 <= v <= 2, "in [0, 2]"),
                                     ("gate", gate, lambda v: v > 0, "> 0 (m)"),
                                     ("max_misses", max_misses, lambda v: v >= 0, ">= 0"),
                                     ("confirm_hits", confirm_hits, lambda v: v >= 1, ">= 1")):
        if not isinstance(value, jax.core.Tracer) and not ok(float(value)):
            raise ValueError(f"make_alpha_beta: {name} must be {allowed}, got {value!r}")

    def init(count: int) -> Tracks:
        return Tracks(pos=jnp.zeros((count, 2), jnp.float32), vel=jnp.zeros((count, 2), jnp.float32),
                      hits=jnp.zeros(count, jnp.int32), misses=jnp.zeros(count, jnp.int32))

    def update(tracks: Tracks, state: EnvState, params: EnvParams) -> Tracks:
        report, seen = sensing.perceived_obstacles(state)
        predicted = tracks.pos + tracks.vel * params.dt
        residual = report - predicted
        tracked = tracks.hits > 0
        fresh = seen & (~tracked | (jnp.linalg.norm(residual, axis=-1) > gate))
        second = seen & ~fresh & (tracks.hits == 1)
        regular = seen & ~fresh & (tracks.hits >= 2)
        pos = jnp.where(fresh[:, None] | second[:, None], report,
                        jnp.where(regular[:, None], predicted + alpha * residual, predicted))
        vel = jnp.where(fresh[:, None], 0.0,
                        jnp.where(second[:, None], (report - tracks.pos) / params.dt,
                                  jnp.where(regular[:, None], tracks.vel + beta / params.dt * residual, tracks.vel)))
        misses = jnp.where(seen, 0, tracks.misses + tracked.astype(jnp.int32))
        dropped = misses > max_misses
        hits = jnp.where(dropped, 0, jnp.where(fresh, 1, tracks.hits + seen.astype(jnp.int32)))
        return Tracks(pos=pos, vel=jnp.where(dropped[:, None], 0.0, vel), hits=hits,
                      misses=jnp.where(dropped, 0, misses))

    return Tracker(init=init, update=update, confirm_hits=confirm_hits)


def tracked_policy(tracker: Tracker, params: EnvParams, act: Callable[[jax.Array, EnvState], jax.Array],
                   view: Callable[..., EnvState] | None = None) -> RecurrentPolicy:
    """A batched RecurrentPolicy that folds each step's reports into `tracker`'s tracks (its carry) and returns
    `act(keys, views)`, each view `view(state, tracks, confirm_hits, params)` (`believed_state` by default)."""
    view = believed_state if view is None else view

    def init(states: EnvState) -> Tracks:
        batch, count = states.obstacle_pos.shape[:2]
        return jax.tree.map(lambda x: jnp.broadcast_to(x, (batch, *x.shape)), tracker.init(count))

    def step(keys: jax.Array, obs: jax.Array, states: EnvState, tracks: Tracks):
        tracks = jax.vmap(tracker.update, in_axes=(0, 0, None))(tracks, states, params)
        views = jax.vmap(view, in_axes=(0, 0, None, None))(states, tracks, tracker.confirm_hits, params)
        return act(keys, views), tracks

    return RecurrentPolicy(init=init, step=step)


def believed_state(state: EnvState, tracks: Tracks, confirm_hits: int | jax.Array, params: EnvParams) -> EnvState:
    """The world as the tracks describe it: the robot at its own estimate, the confirmed tracks as
    obstacles (predicted over the sensor's latency), the true radii of their slots."""
    lag = state.sensing.levels.latency.astype(jnp.float32) * params.dt
    return state.replace(robot_pos=sensing.perceived_robot_pos(state), obstacle_pos=tracks.pos + tracks.vel * lag,
                         obstacle_vel=tracks.vel, obstacle_active=tracks.hits.astype(jnp.float32) >= confirm_hits)


TUNED: dict[str, dict[str, dict[str, float]]] = {
    "potential_field": {
        "low": dict(alpha=1.0, beta=0.3, gate=0.5, confirm_hits=1.0),
        "medium": dict(alpha=0.7, beta=0.3, gate=1.5, confirm_hits=2.0),
        "high": dict(alpha=0.4, beta=0.1, gate=1.5, confirm_hits=1.0),
    },
    "vortex_field": {
        "low": dict(alpha=0.4, beta=0.1, gate=0.5, confirm_hits=2.0),
        "medium": dict(alpha=1.0, beta=1.0, gate=0.5, confirm_hits=1.0),
        "high": dict(alpha=0.7, beta=0.1, gate=1.5, confirm_hits=2.0),
    },
    "velocity_obstacle": {
        "low": dict(alpha=0.4, beta=0.3, gate=0.5, confirm_hits=2.0),
        "medium": dict(alpha=0.4, beta=0.1, gate=1.5, confirm_hits=1.0),
        "high": dict(alpha=0.4, beta=0.1, gate=1.5, confirm_hits=1.0),
    },
    "dynamic_window": {
        "low": dict(alpha=0.7, beta=0.3, gate=0.5, confirm_hits=1.0),
        "medium": dict(alpha=0.4, beta=0.1, gate=1.5, confirm_hits=2.0),
        "high": dict(alpha=0.4, beta=0.1, gate=1.5, confirm_hits=1.0),
    },
}
"""Tracker gains per planner and sensing level, as chosen by `python -m jaxplan.tune_trackers` on the validation
split (docs/tracker_tuning.json)."""


def gains_for(planner: str, level: str) -> dict[str, float]:
    """The gains `planner` uses at sensing `level`: TUNED's, or DEFAULT_GAINS where none were tuned."""
    return {**DEFAULT_GAINS, **TUNED.get(planner, {}).get(level, {})}
