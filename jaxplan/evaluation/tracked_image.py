"""A learned policy that reads an image of the tracks: the planners' perception, drawn for a network.

Under noisy sensing a classical planner reads the tracks of an alpha-beta tracker
(`jaxplan.evaluation.tracking`), never the raw reports. `tracked_image_policy` gives an image
policy the same pipeline a robot would run: detector, tracker, then the sensor draws the
confirmed tracks (predicted over the latency, as the planners get them) around the robot's own
position estimate, and the network reads that image. The motion layers see each track's filtered
velocity (its previous position is drawn one step back along it), not the difference of two noisy
reports. With sensing off and a tracker that keeps every report (alpha = beta = 1, confirmation
after one report), the image is the one drawn from the truth, up to float rounding at a disk's edge.
"""

from __future__ import annotations

from collections.abc import Callable

import jax
import jax.numpy as jnp

from jaxplan.evaluation import tracking
from jaxplan.evaluation.rollouts import Policy, RecurrentPolicy
from jaxplan.world.params import EnvParams
from jaxplan.world.state import EnvState


def drawn_state(state: EnvState, tracks: tracking.Tracks, confirm_hits: int | jax.Array,
                params: EnvParams) -> EnvState:
    """The believed world (`tracking.believed_state`) as a state perceived exactly, so the sensor
    draws the tracks themselves, each one step back along its velocity as the previous frame."""
    believed = tracking.believed_state(state, tracks, confirm_hits, params)
    exact = believed.sensing.replace(
        obstacle_offset=jnp.zeros_like(believed.sensing.obstacle_offset),
        prev_obstacle_offset=jnp.zeros_like(believed.sensing.prev_obstacle_offset),
        missed=jnp.zeros_like(believed.sensing.missed), prev_missed=jnp.zeros_like(believed.sensing.prev_missed),
        phantom=jnp.zeros_like(believed.sensing.phantom), prev_phantom=jnp.zeros_like(believed.sensing.prev_phantom),
        robot_offset=jnp.zeros_like(believed.sensing.robot_offset))
    return believed.replace(obstacle_prev_pos=believed.obstacle_pos - believed.obstacle_vel * params.dt,
                            sensing=exact)


def tracked_image_policy(policy: Policy, observe: Callable[[EnvState, EnvParams], jax.Array], params: EnvParams,
                         tracker: tracking.Tracker) -> RecurrentPolicy:
    """`policy` (batched keys, images, states -> actions) on `observe`'s image of the tracks, as a RecurrentPolicy."""
    return tracking.tracked_policy(
        tracker, params, lambda keys, drawn: policy(keys, jax.vmap(observe, in_axes=(0, None))(drawn, params), drawn),
        view=drawn_state)
