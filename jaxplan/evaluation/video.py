"""Episode pictures from a recorded `rollouts.Trajectory`: GIF videos and the paper's filmstrip.

Green robot, blue obstacles, the reference in grey, the path so far in dark green, the goal
as a ring. Frames are drawn with numpy in the arena frame (not the robot's egocentric view)
and written with Pillow, which matplotlib already depends on.
"""

from __future__ import annotations

import numpy as np

ROBOT = (40, 170, 60)
TRAIL = (20, 90, 30)
OBSTACLE = (50, 100, 220)
REFERENCE = (170, 170, 170)
GOAL = (230, 150, 30)
BACKGROUND = (255, 255, 255)


def _episode(trajectory, index: int) -> dict[str, np.ndarray]:
    """One episode's arrays in numpy, cut to its live steps."""
    live = np.asarray(trajectory.live)[:, index]
    steps = int(live.sum())
    take = lambda x: np.asarray(x)[:steps, index]  # noqa: E731
    return {"robot": take(trajectory.robot_pos), "obstacles": take(trajectory.obstacle_pos),
            "radius": np.asarray(trajectory.obstacle_radius)[index], "active": take(trajectory.obstacle_active),
            "path": np.asarray(trajectory.path)[index], "goal": np.asarray(trajectory.goal)[index]}


def _segment_mask(x, y, a, b, width):
    along = b - a
    t = np.clip(((x - a[0]) * along[0] + (y - a[1]) * along[1]) / max(float(along @ along), 1e-12), 0, 1)
    return np.hypot(x - a[0] - t * along[0], y - a[1] - t * along[1]) <= width


def draw_frames(trajectory, index: int, arena: tuple[float, float], robot_radius: float,
                pixels_per_m: int = 24) -> np.ndarray:
    """Every live frame of episode `index`, (T, H, W, 3) uint8, y pointing up."""
    episode = _episode(trajectory, index)
    width, height = int(arena[0] * pixels_per_m), int(arena[1] * pixels_per_m)
    x = (np.arange(width) + 0.5) / pixels_per_m
    y = (height - np.arange(height) - 0.5) / pixels_per_m
    x, y = np.meshgrid(x, y)
    base = np.empty((height, width, 3), np.uint8)
    base[:] = BACKGROUND
    line = 1.0 / pixels_per_m
    path = episode["path"]
    for a, b in zip(path[:-1], path[1:]):
        base[_segment_mask(x, y, a, b, line)] = REFERENCE
    ring = np.abs(np.hypot(x - episode["goal"][0], y - episode["goal"][1]) - 0.3) <= line
    base[ring] = GOAL
    frames, trail = [], base.copy()
    for t in range(episode["robot"].shape[0]):
        if t > 0:
            trail[_segment_mask(x, y, episode["robot"][t - 1], episode["robot"][t], line)] = TRAIL
        frame = trail.copy()
        for pos, radius, active in zip(episode["obstacles"][t], episode["radius"], episode["active"][t]):
            if active:
                frame[np.hypot(x - pos[0], y - pos[1]) <= radius] = OBSTACLE
        robot = episode["robot"][t]
        frame[np.hypot(x - robot[0], y - robot[1]) <= robot_radius] = ROBOT
        frames.append(frame)
    return np.stack(frames)


def write_gif(path: str, frames: np.ndarray, fps: float = 10.0) -> None:
    """An endlessly looping GIF of (T, H, W, 3) uint8 frames."""
    from PIL import Image

    images = [Image.fromarray(frame) for frame in frames]
    images[0].save(path, save_all=True, append_images=images[1:], duration=int(round(1000 / fps)), loop=0)


def write_filmstrip(path: str, frames: np.ndarray, panels: int = 5, gap: int = 4) -> list[int]:
    """`panels` evenly spaced frames side by side as a PNG (the paper's figure 4); returns their indices."""
    from PIL import Image

    chosen = np.unique(np.linspace(0, frames.shape[0] - 1, panels).round().astype(int))
    height, width = frames.shape[1:3]
    strip = np.full((height, len(chosen) * (width + gap) - gap, 3), 80, np.uint8)
    for slot, index in enumerate(chosen):
        strip[:, slot * (width + gap): slot * (width + gap) + width] = frames[index]
    Image.fromarray(strip).save(path)
    return chosen.tolist()
