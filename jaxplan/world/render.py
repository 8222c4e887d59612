"""The egocentric sensor: an image centred on the robot, drawn with jnp ops only.

Every shape drawn is convex, so each one covers one run of pixels per image row. The
rasteriser computes that run's first and last column per row (cheap: rows, not
pixels), turns it into a row bitmask of 32-pixel words, ORs the bitmasks of all
shapes in a layer, and expands the bits to uint8 pixels once per channel. Per-pixel
work is then a shift and a mask, whatever the number of obstacles.

Pixel (row, col) shows the world point at its centre; row 0 is the top (largest y).
The image shows what the robot perceives (`jaxplan.world.sensing`): reported obstacles, centred on
where the robot believes it is; with sensing off that is the true state.
"""

from __future__ import annotations

import functools
from collections.abc import Callable

import jax
import jax.numpy as jnp

from jaxplan.world import sensing
from jaxplan.world.params import EnvParams
from jaxplan.world.state import EnvState

SensorFn = Callable[[EnvState, EnvParams], jax.Array]

_BIG = 1e6  # m; an "everything" half-line
_WORD = 32


def _slab(coef: jax.Array, low: jax.Array, high: jax.Array) -> tuple[jax.Array, jax.Array]:
    """The x with coef * x in [low, high], as an interval (all or nothing when coef is 0)."""
    flat = jnp.abs(coef) < 1e-9
    safe = jnp.where(flat, 1.0, coef)
    a, b = low / safe, high / safe
    inside = (low <= 0) & (0 <= high)
    lo = jnp.where(flat, jnp.where(inside, -_BIG, _BIG), jnp.minimum(a, b))
    hi = jnp.where(flat, jnp.where(inside, _BIG, -_BIG), jnp.maximum(a, b))
    return lo, hi


def _normalise_empty(lo: jax.Array, hi: jax.Array) -> tuple[jax.Array, jax.Array]:
    empty = lo > hi
    return jnp.where(empty, _BIG, lo), jnp.where(empty, -_BIG, hi)


def disk_runs(centre: jax.Array, radius: jax.Array, row_y: jax.Array,
              active: jax.Array | None = None) -> tuple[jax.Array, jax.Array]:
    """x-interval of disks (M, 2), radii (M,) on each row line y = row_y (R,): two (M, R) arrays.

    Disks with `active` (M,) False cover nothing.
    """
    dy = row_y[None, :] - centre[:, 1:2]
    half2 = radius[:, None] ** 2 - dy**2
    if active is not None:
        half2 = jnp.where(active[:, None], half2, -1.0)
    half = jnp.sqrt(jnp.maximum(half2, 0.0))
    lo, hi = centre[:, 0:1] - half, centre[:, 0:1] + half
    return jnp.where(half2 >= 0, lo, _BIG), jnp.where(half2 >= 0, hi, -_BIG)


def _rectangle_runs(seg_start: jax.Array, seg_end: jax.Array, width: jax.Array,
                    row_y: jax.Array) -> tuple[jax.Array, jax.Array]:
    """x-interval of the rectangle of each capsule (M, 2) -> (M, 2), half widths (M,): two (M, R) arrays."""
    along = seg_end - seg_start
    length = jnp.linalg.norm(along, axis=-1, keepdims=True)
    unit = jnp.where(length > 1e-9, along / jnp.maximum(length, 1e-9), jnp.array([1.0, 0.0]))
    ux, uy = unit[:, 0:1], unit[:, 1:2]
    dy = row_y[None, :] - seg_start[:, 1:2]
    # Rectangle: 0 <= (p - a).u <= length and |(p - a).n| <= w, n = (-uy, ux), p = (x, y).
    lo_along, hi_along = _slab(ux, -dy * uy, length - dy * uy)
    lo_across, hi_across = _slab(-uy, -width[:, None] - dy * ux, width[:, None] - dy * ux)
    return _normalise_empty(jnp.maximum(lo_along, lo_across) + seg_start[:, 0:1],
                            jnp.minimum(hi_along, hi_across) + seg_start[:, 0:1])


def capsule_runs(seg_start: jax.Array, seg_end: jax.Array, half_width: jax.Array,
                 row_y: jax.Array) -> tuple[jax.Array, jax.Array]:
    """x-interval of thick segments (M, 2) -> (M, 2), half widths () or (M,), on each row line: two (M, R) arrays.

    A capsule is two end disks and a rectangle; its intersection with a line is convex,
    so the hull of the three pieces' intervals is exact.
    """
    width = jnp.broadcast_to(half_width, seg_start.shape[:1])
    rect = _rectangle_runs(seg_start, seg_end, width, row_y)
    start = disk_runs(seg_start, width, row_y)
    end = disk_runs(seg_end, width, row_y)
    return (jnp.minimum(jnp.minimum(start[0], end[0]), rect[0]),
            jnp.maximum(jnp.maximum(start[1], end[1]), rect[1]))


def polyline_runs(points: jax.Array, half_width: jax.Array, row_y: jax.Array) -> tuple[jax.Array, jax.Array]:
    """`capsule_runs(points[:-1], points[1:], ...)` of a polyline (K, 2), two (K - 1, R) arrays, with each
    point's disk computed once (one segment's end is the next one's start): the same values."""
    width = jnp.broadcast_to(half_width, points.shape[:1])
    rect = _rectangle_runs(points[:-1], points[1:], width[1:], row_y)
    lo, hi = disk_runs(points, width, row_y)
    return (jnp.minimum(jnp.minimum(lo[:-1], lo[1:]), rect[0]), jnp.maximum(jnp.maximum(hi[:-1], hi[1:]), rect[1]))


def runs_to_bits(lo: jax.Array, hi: jax.Array, first_col_x: jax.Array, params: EnvParams) -> jax.Array:
    """Row bitmasks (words, R) uint32 of the union of x-intervals (M, R).

    Column c covers x = first_col_x + c * pixel_size; a pixel is set when its centre lies
    in an interval. Bit b of word w is column 32 * w + b. Rows stay the minor axis
    throughout, which XLA's CPU backend vectorises well.
    """
    size = params.image_size
    first = jnp.clip(jnp.ceil((lo - first_col_x) / params.pixel_size), 0, size).astype(jnp.int32)
    last = jnp.clip(jnp.floor((hi - first_col_x) / params.pixel_size), -1, size - 1).astype(jnp.int32)
    base = jnp.arange(0, size, _WORD, dtype=jnp.int32)[:, None, None]  # (words, 1, 1)
    below_first = jnp.clip(first[None] - base, 0, _WORD).astype(jnp.uint32)
    below_end = jnp.clip(last[None] + 1 - base, 0, _WORD).astype(jnp.uint32)
    one = jnp.uint32(1)
    # (1 << k) - 1 sets the k lowest bits; XLA defines 1 << 32 as 0, so k = 32 sets all.
    bits = ((one << below_end) - one) & ~((one << below_first) - one)  # (words, M, R)
    # An unrolled OR, not a reduce: XLA's CPU backend vectorises a fused reduce over a
    # short axis only for some lengths (8 yes, 7 no: six times slower).
    return functools.reduce(jnp.bitwise_or, [bits[:, m] for m in range(bits.shape[1])])


def bits_to_pixels(bits: jax.Array, size: int) -> jax.Array:
    """Row bitmasks (C, words, R) of C channels to an (R, size, C) uint8 image of 0 and 255.

    Up to four channels are packed as the bytes of one uint32 per pixel and bitcast:
    XLA's CPU backend writes that interleaved layout several times faster than a stack.
    """
    shifts = jnp.arange(_WORD, dtype=jnp.uint32)
    planes = []
    for first in range(0, bits.shape[0], 4):
        packed = jnp.zeros((bits.shape[2], bits.shape[1], _WORD), jnp.uint32)
        for byte, channel in enumerate(bits[first:first + 4]):
            set_bits = (channel.T[..., None] >> shifts) & jnp.uint32(1)
            packed = packed | (set_bits * jnp.uint32(255 << (8 * byte)))
        pixels = jax.lax.bitcast_convert_type(packed.reshape(bits.shape[2], -1)[:, :size], jnp.uint8)
        planes.append(pixels[..., :min(4, bits.shape[0] - first)])
    return planes[0] if len(planes) == 1 else jnp.concatenate(planes, axis=-1)


def _layers(state: EnvState, params: EnvParams, row_y: jax.Array) -> dict[str, Callable[[], tuple]]:
    """Each layer's x-intervals per row, computed only if a channel asks for it."""

    def obstacles(pos: jax.Array, visible: jax.Array) -> tuple[jax.Array, jax.Array]:
        return disk_runs(pos, state.obstacle_radius, row_y, visible)

    def obstacles_motion() -> tuple[jax.Array, jax.Array]:
        # Each report swept along its last displacement, motion_steps steps ahead: the image's two frames
        # differ by one or two pixels at the world's speeds, this shows the same velocity at several times
        # that scale (and, as the frames do, amplifies a noisy report's error by as much).
        pos, visible = sensing.perceived_obstacles(state)
        prev_pos, prev_visible = sensing.perceived_prev_obstacles(state)
        ahead = pos + params.motion_steps * jnp.where((visible & prev_visible)[:, None], pos - prev_pos, 0.0)
        lo, hi = capsule_runs(pos, ahead, state.obstacle_radius, row_y)
        return jnp.where(visible[:, None], lo, _BIG), jnp.where(visible[:, None], hi, -_BIG)

    def outside() -> tuple[jax.Array, jax.Array]:
        # Drawn as the complement of the arena: the arena's run, inverted later.
        in_rows = (row_y >= 0) & (row_y <= params.arena_height)
        return (jnp.where(in_rows, 0.0, _BIG)[None], jnp.where(in_rows, params.arena_width, -_BIG)[None])

    half_width = params.path_width_px * params.pixel_size / 2
    return {
        "obstacles": lambda: obstacles(*sensing.perceived_obstacles(state)),
        "obstacles_prev": lambda: obstacles(*sensing.perceived_prev_obstacles(state)),
        "obstacles_motion": obstacles_motion,
        "path": lambda: polyline_runs(state.path, half_width, row_y),
        "goal": lambda: disk_runs(state.goal[None], jnp.reshape(params.goal_radius, (1,)), row_y),
        "outside": outside,
    }


def egocentric_image(state: EnvState, params: EnvParams) -> jax.Array:
    """The default sensor: a (image_size, image_size, len(channels)) uint8 image.

    Each channel is the union of the layers its spec names ('obstacles+outside').
    """
    size = params.image_size
    offsets = (jnp.arange(size, dtype=jnp.float32) - (size - 1) / 2) * params.pixel_size
    centre = sensing.perceived_robot_pos(state)
    row_y = centre[1] - offsets
    first_col_x = centre[0] + offsets[0]
    layers = _layers(state, params, row_y)
    bits: dict[str, jax.Array] = {}
    for name in sorted({layer for spec in params.channels for layer in spec.split("+")}):
        bits[name] = runs_to_bits(*layers[name](), first_col_x, params)
    if "outside" in bits:
        bits["outside"] = ~bits["outside"]
    channels = []
    for spec in params.channels:
        union = bits[spec.split("+")[0]]
        for layer in spec.split("+")[1:]:
            union = union | bits[layer]
        channels.append(union)
    # Materialise the few bitmask words: fused into the per-pixel loop below, XLA's CPU
    # backend would recompute every shape's run for every pixel.
    return bits_to_pixels(jax.lax.optimization_barrier(jnp.stack(channels)), size)
