"""An alpha-beta filter per obstacle slot: the step a robot runs between its detector and its planner.

Each slot is one track (association by slot, as a detector with identities gives it). Per report:

- no track yet, or the report lies more than `gate` m from the prediction: start one there,
  velocity zero;
- the second report of a track: velocity from the two fixes;
- later reports: predict with the velocity, correct by `alpha` of the residual in position
  and `beta / dt` of it in velocity;
- no report: coast on the prediction; after `max_misses` reports missed in a row, drop.

A track is believed once it has `confirm_hits` reports, which keeps one-off phantoms out, and is
predicted forward over the sensor's latency, which the robot knows. The detector
(`jaxplan.world.sensing`) runs it inside the world when `EnvParams.sensing_tracker` is 1, so a
policy trains on images of the tracks; `jaxplan.evaluation.perception` runs it beside a planner.
Every gain may be traced.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp

from jaxplan.world.state import Tracks


def update(tracks: Tracks, report: jax.Array, seen: jax.Array, dt: jax.Array | float, alpha: jax.Array | float,
           beta: jax.Array | float, gate: jax.Array | float, max_misses: jax.Array | int) -> Tracks:
    """`tracks` with one step's reports folded in: positions (N, 2), and which slots hold one (N,) bool."""
    predicted = tracks.pos + tracks.vel * dt
    residual = report - predicted
    tracked = tracks.hits > 0
    fresh = seen & (~tracked | (jnp.linalg.norm(residual, axis=-1) > gate))
    second = seen & ~fresh & (tracks.hits == 1)
    regular = seen & ~fresh & (tracks.hits >= 2)
    pos = jnp.where(fresh[:, None] | second[:, None], report,
                    jnp.where(regular[:, None], predicted + alpha * residual, predicted))
    vel = jnp.where(fresh[:, None], 0.0,
                    jnp.where(second[:, None], (report - tracks.pos) / dt,
                              jnp.where(regular[:, None], tracks.vel + beta / dt * residual, tracks.vel)))
    misses = jnp.where(seen, 0, tracks.misses + tracked.astype(jnp.int32))
    dropped = misses.astype(jnp.float32) > jnp.asarray(max_misses, jnp.float32)  # a gain may be traced, int or float
    hits = jnp.where(dropped, 0, jnp.where(fresh, 1, tracks.hits + seen.astype(jnp.int32)))
    return Tracks(pos=pos, vel=jnp.where(dropped[:, None], 0.0, vel), hits=hits, misses=jnp.where(dropped, 0, misses))


def believed(tracks: Tracks, confirm_hits: jax.Array | int, lag: jax.Array | float) -> tuple[jax.Array, jax.Array]:
    """Where the confirmed tracks are now, `lag` s after their reports: positions (N, 2) and which are believed (N,)."""
    return tracks.pos + tracks.vel * lag, tracks.hits.astype(jnp.float32) >= jnp.asarray(confirm_hits, jnp.float32)
