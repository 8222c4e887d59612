"""Perception for the methods compared under noisy sensing: what a tracker makes of the detector's reports.

The detector (`jaxplan.world.sensing`) reports positions only, noisy, sometimes late, sometimes
missing, sometimes phantom. A robot's planner would not read those raw: it tracks each
obstacle with a constant-velocity filter (`jaxplan.world.tracker`, whose docstring gives the
rules) and plans on the estimates. `believed_state` is the true state with the robot's own
estimate of its position and the confirmed tracks, predicted over the latency, in place of the
obstacles: the planners of `jaxplan.evaluation.planners` run on it unchanged (`tracked_policy`).

`tracked_image_policy` gives an image policy the same pipeline: detector, tracker, then the sensor
draws the confirmed tracks (predicted over the latency, as the planners get them) around the robot's
own position estimate, and the network reads that image. The motion layers see each track's filtered
velocity (its previous position is drawn one step back along it), not the difference of two noisy
reports. With sensing off and a tracker that keeps every report (alpha = beta = 1, confirmation
after one report), the image is the one drawn from the truth, up to float rounding at a disk's edge.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import NamedTuple

import jax
import jax.numpy as jnp

from jaxplan.evaluation.rollouts import Policy, RecurrentPolicy
from jaxplan.world import sensing
from jaxplan.world import tracker as track_filter
from jaxplan.world.params import TRACKER_GAINS, EnvParams
from jaxplan.world.state import EnvState, Tracks, empty_tracks

__all__ = ["DEFAULT_GAINS", "TUNED", "Tracker", "Tracks", "believed_state", "drawn_state", "gains_for",
           "make_alpha_beta", "tracked_image_policy", "tracked_policy"]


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
    values = dict(alpha=alpha, beta=beta, gate=gate, confirm_hits=confirm_hits, max_misses=max_misses)
    for name, (ok, allowed) in TRACKER_GAINS.items():
        if not isinstance(values[name], jax.core.Tracer) and not ok(float(values[name])):
            raise ValueError(f"make_alpha_beta: {name} must be {allowed}, got {values[name]!r}")

    def update(tracks: Tracks, state: EnvState, params: EnvParams) -> Tracks:
        report, seen = sensing.perceived_obstacles(state)
        return track_filter.update(tracks, report, seen, params.dt, alpha, beta, gate, max_misses)

    return Tracker(init=empty_tracks, update=update, confirm_hits=confirm_hits)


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
    pos, confirmed = track_filter.believed(tracks, confirm_hits, lag)
    return state.replace(robot_pos=sensing.perceived_robot_pos(state), obstacle_pos=pos, obstacle_vel=tracks.vel,
                         obstacle_active=confirmed)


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
"""Tracker gains per planner and sensing level, as chosen by `python -m studies.sensing.tune_trackers` on the validation
split (the sensing study's tracker tuning)."""


def gains_for(planner: str, level: str) -> dict[str, float]:
    """The gains `planner` uses at sensing `level`: TUNED's, or DEFAULT_GAINS where none were tuned."""
    return {**DEFAULT_GAINS, **TUNED.get(planner, {}).get(level, {})}


def drawn_state(state: EnvState, tracks: Tracks, confirm_hits: int | jax.Array,
                params: EnvParams) -> EnvState:
    """The believed world (`believed_state`) as a state perceived exactly, so the sensor
    draws the tracks themselves, each one step back along its velocity as the previous frame."""
    believed = believed_state(state, tracks, confirm_hits, params)
    exact = believed.sensing.replace(
        obstacle_offset=jnp.zeros_like(believed.sensing.obstacle_offset),
        prev_obstacle_offset=jnp.zeros_like(believed.sensing.prev_obstacle_offset),
        missed=jnp.zeros_like(believed.sensing.missed), prev_missed=jnp.zeros_like(believed.sensing.prev_missed),
        phantom=jnp.zeros_like(believed.sensing.phantom), prev_phantom=jnp.zeros_like(believed.sensing.prev_phantom),
        robot_offset=jnp.zeros_like(believed.sensing.robot_offset))
    return believed.replace(obstacle_prev_pos=believed.obstacle_pos - believed.obstacle_vel * params.dt,
                            sensing=exact)


def tracked_image_policy(policy: Policy, observe: Callable[[EnvState, EnvParams], jax.Array], params: EnvParams,
                         tracker: Tracker) -> RecurrentPolicy:
    """`policy` (batched keys, images, states -> actions) on `observe`'s image of the tracks, as a RecurrentPolicy."""
    return tracked_policy(
        tracker, params, lambda keys, drawn: policy(keys, jax.vmap(observe, in_axes=(0, None))(drawn, params), drawn),
        view=drawn_state)
