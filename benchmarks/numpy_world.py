"""The same ball world in batched NumPy: the baseline the JAX world is timed against.

Written the way a careful NumPy user would: every operation is vectorised over the
environments, obstacle disks are drawn only in a small patch of pixels around each
one (fancy-indexed into a padded image), the reference trajectory by per-row runs
compared against the columns, and segments of zero length in every environment are
skipped. Scenario generation is not timed; states come from the JAX world.
"""

from __future__ import annotations

import numpy as np

from jaxplan.world.dynamics import action_directions
from jaxplan.world.params import EnvParams


class NumpyWorld:
    """A batch of worlds as float32 arrays with a leading environment axis."""

    def __init__(self, state, params: EnvParams):
        self.params = params
        for name in ("robot_pos", "obstacle_pos", "obstacle_vel", "obstacle_radius", "obstacle_active",
                     "obstacle_prev_pos", "goal", "path", "time"):
            setattr(self, name, np.array(getattr(state, name)))
        self.actions = action_directions(params) * np.float32(params.robot_speed)

    def step(self, action: np.ndarray, render: bool = True) -> tuple[np.ndarray | None, np.ndarray]:
        """Move, check swept collisions, and render (unless told not to); returns (observations, collided)."""
        p = self.params
        dt = np.float32(p.dt)
        robot_vel = self.actions[action]
        radius = self.obstacle_radius[..., None]
        low, high = radius, np.array([p.arena_width, p.arena_height], np.float32) - radius
        pos, vel = self.obstacle_pos, self.obstacle_vel
        with np.errstate(divide="ignore", invalid="ignore"):
            bounce = np.where(vel == 0, np.inf, (np.where(vel > 0, high, low) - pos) / vel)
        bounce = np.clip(bounce, 0, dt)
        knots = np.stack([np.zeros_like(bounce[..., 0]), bounce.min(-1), bounce.max(-1),
                          np.full_like(bounce[..., 0], dt)])  # (4, E, N)
        unfolded = pos + vel * knots[..., None]
        folded = np.where(unfolded > high, 2 * high - unfolded, np.where(unfolded < low, 2 * low - unfolded, unfolded))
        relative = folded - (self.robot_pos[:, None] + robot_vel[:, None] * knots[..., None])
        start, end = relative[:-1], relative[1:]
        along = end - start
        t = np.clip(-np.sum(start * along, -1) / np.maximum(np.sum(along * along, -1), 1e-12), 0, 1)
        closest = np.linalg.norm(start + t[..., None] * along, axis=-1).min(0)
        robot_end = self.robot_pos + robot_vel * dt
        hit_wall = np.any((robot_end <= p.robot_radius)
                          | (robot_end >= np.array([p.arena_width, p.arena_height]) - p.robot_radius), -1)
        collided = np.any(self.obstacle_active & (closest <= p.robot_radius + self.obstacle_radius), -1) | hit_wall
        final_unfolded = pos + vel * dt
        flipped = (final_unfolded > high) | (final_unfolded < low)
        self.obstacle_prev_pos = pos
        self.obstacle_pos = folded[-1]
        self.obstacle_vel = np.where(flipped, -vel, vel)
        self.robot_pos = robot_end
        self.time = self.time + 1
        return (self.render() if render else None), collided

    def render(self) -> np.ndarray:
        p = self.params
        size, pixel = p.image_size, np.float32(p.pixel_size)
        offsets = (np.arange(size, dtype=np.float32) - (size - 1) / 2) * pixel
        col_x = self.robot_pos[:, 0:1] + offsets  # (E, W)
        row_y = self.robot_pos[:, 1:2] - offsets  # (E, H)
        layers = {
            "obstacles": lambda: self._disks(self.obstacle_pos, self.obstacle_radius, self.obstacle_active),
            "obstacles_prev": lambda: self._disks(self.obstacle_prev_pos, self.obstacle_radius, self.obstacle_active),
            "goal": lambda: self._disks(self.goal[:, None], np.full((len(self.goal), 1), p.goal_radius, np.float32),
                                        np.ones((len(self.goal), 1), bool)),
            "path": lambda: self._path(col_x, row_y),
            "outside": lambda: ((col_x < 0) | (col_x > p.arena_width))[:, None, :]
            | ((row_y < 0) | (row_y > p.arena_height))[:, :, None],
        }
        drawn = {name: layers[name]() for name in {n for spec in p.channels for n in spec.split("+")}}
        image = np.empty((len(self.robot_pos), size, size, len(p.channels)), np.uint8)
        for channel, spec in enumerate(p.channels):
            union = drawn[spec.split("+")[0]]
            for name in spec.split("+")[1:]:
                union = union | drawn[name]
            image[..., channel] = union * np.uint8(255)
        return image

    def _disks(self, centres: np.ndarray, radii: np.ndarray, active: np.ndarray) -> np.ndarray:
        """Disks (E, M) drawn pixel by pixel inside a patch around each one."""
        p = self.params
        size, pixel = p.image_size, np.float32(p.pixel_size)
        envs = len(centres)
        half = int(np.ceil(radii.max() / pixel)) + 1
        patch = np.arange(-half, half + 1)
        padded = np.zeros((envs, size + 2 * half + 2, size + 2 * half + 2), bool)
        env_index = np.arange(envs)[:, None, None]
        for slot in range(centres.shape[1]):
            # Continuous pixel coordinates of the centre: column u, row v.
            u = (centres[:, slot, 0] - self.robot_pos[:, 0]) / pixel + (size - 1) / 2
            v = (self.robot_pos[:, 1] - centres[:, slot, 1]) / pixel + (size - 1) / 2
            cols = np.clip(np.round(u).astype(np.int64)[:, None] + patch, -half - 1, size + half)  # (E, P)
            rows = np.clip(np.round(v).astype(np.int64)[:, None] + patch, -half - 1, size + half)
            dx = (cols - u[:, None]) * pixel
            dy = (rows - v[:, None]) * pixel
            inside = (dy[:, :, None] ** 2 + dx[:, None, :] ** 2 <= radii[:, slot, None, None] ** 2)
            inside &= active[:, slot, None, None]
            r_index, c_index = rows[:, :, None] + half + 1, cols[:, None, :] + half + 1
            padded[env_index, r_index, c_index] |= inside
        return padded[:, half + 1: half + 1 + size, half + 1: half + 1 + size]

    def _path(self, col_x: np.ndarray, row_y: np.ndarray) -> np.ndarray:
        """Thick polyline: each segment's x-interval per row, compared against the columns."""
        p = self.params
        half_width = np.float32(p.path_width_px * p.pixel_size / 2)
        drawn = np.zeros((len(col_x), row_y.shape[1], col_x.shape[1]), bool)
        for a, b in zip(np.moveaxis(self.path[:, :-1], 1, 0), np.moveaxis(self.path[:, 1:], 1, 0)):
            if not np.any(np.any(a != b, -1)):
                continue
            lo, hi = _capsule_runs(a, b, half_width, row_y)
            drawn |= (col_x[:, None, :] >= lo[..., None]) & (col_x[:, None, :] <= hi[..., None])
        return drawn


def _capsule_runs(a, b, w, row_y):
    """x-interval (E, H) of the capsule a-b of half-width w on each row line."""
    big = np.float32(1e6)

    def disk(c):
        dy = row_y - c[:, 1:2]
        h2 = w * w - dy * dy
        h = np.sqrt(np.maximum(h2, 0))
        return np.where(h2 >= 0, c[:, 0:1] - h, big), np.where(h2 >= 0, c[:, 0:1] + h, -big)

    along = b - a
    length = np.linalg.norm(along, axis=-1, keepdims=True)
    unit = np.where(length > 1e-9, along / np.maximum(length, 1e-9), np.array([1.0, 0.0], np.float32))
    ux, uy = unit[:, 0:1], unit[:, 1:2]
    dy = row_y - a[:, 1:2]

    def slab(coef, low, high):
        flat = np.abs(coef) < 1e-9
        safe = np.where(flat, 1.0, coef)
        inside = (low <= 0) & (high >= 0)
        lo = np.where(flat, np.where(inside, -big, big), np.minimum(low / safe, high / safe))
        hi = np.where(flat, np.where(inside, big, -big), np.maximum(low / safe, high / safe))
        return lo, hi

    lo1, hi1 = slab(ux, -dy * uy, length - dy * uy)
    lo2, hi2 = slab(-uy, -w - dy * ux, w - dy * ux)
    lo_r, hi_r = np.maximum(lo1, lo2) + a[:, 0:1], np.minimum(hi1, hi2) + a[:, 0:1]
    empty = lo_r > hi_r
    lo_r, hi_r = np.where(empty, big, lo_r), np.where(empty, -big, hi_r)
    (lo_a, hi_a), (lo_b, hi_b) = disk(a), disk(b)
    return np.minimum(np.minimum(lo_a, lo_b), lo_r), np.maximum(np.maximum(hi_a, hi_b), hi_r)
