"""Small geometric kernels shared by the dynamics, rewards, sensor and planners."""

from __future__ import annotations

import jax
import jax.numpy as jnp

_EPS = 1e-12


def point_segment_distance(point: jax.Array, seg_start: jax.Array, seg_end: jax.Array) -> jax.Array:
    """Distance from `point` (..., 2) to the segment seg_start -> seg_end (..., 2); zero-length safe."""
    along = seg_end - seg_start
    t = jnp.sum((point - seg_start) * along, -1) / jnp.maximum(jnp.sum(along * along, -1), _EPS)
    closest = seg_start + jnp.clip(t, 0.0, 1.0)[..., None] * along
    return jnp.linalg.norm(point - closest, axis=-1)


def min_distance_linear(rel_start: jax.Array, rel_end: jax.Array) -> jax.Array:
    """Smallest distance between two points moving linearly over one interval.

    rel_start and rel_end (..., 2) are the second point's position relative to the
    first at the interval's ends; relative motion is then linear too, so the answer
    is the distance from the origin to that segment.
    """
    return point_segment_distance(jnp.zeros_like(rel_start), rel_start, rel_end)


def polyline_distance(point: jax.Array, polyline: jax.Array) -> jax.Array:
    """Distance from `point` (2,) to a polyline (K, 2); repeated points add nothing."""
    return jnp.min(point_segment_distance(point, polyline[:-1], polyline[1:]))


def fold_into(x: jax.Array, low: jax.Array, high: jax.Array) -> tuple[jax.Array, jax.Array]:
    """Reflect x back into [low, high] once; returns the position and the velocity sign (+1/-1)."""
    above, below = x > high, x < low
    folded = jnp.where(above, 2 * high - x, jnp.where(below, 2 * low - x, x))
    return folded, jnp.where(above | below, -1.0, 1.0).astype(x.dtype)
