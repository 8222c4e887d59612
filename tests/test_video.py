"""GIFs and filmstrips are written and read back with the right size and frame count."""

import jax
import numpy as np
from PIL import Image

import jaxplan
from jaxplan.evaluation import planners, rollouts, video


def test_gif_and_filmstrip_round_trip(tmp_path):
    env, params = jaxplan.make("crossing")
    policy = planners.planner_policy(planners.PLANNERS["velocity_obstacle"], params)
    trajectory = jax.jit(lambda key: rollouts.record(env, params, policy, key, 2, 80))(jax.random.key(0))
    frames = video.draw_frames(trajectory, 1, (10.0, 10.0), 0.3, pixels_per_m=10)
    live = int(np.asarray(trajectory.live)[:, 1].sum())
    assert frames.shape == (live, 100, 100, 3) and frames.dtype == np.uint8
    # The robot's colour sits where the robot starts: (x, y) -> (column x * 10, row 100 - y * 10).
    start = np.asarray(trajectory.robot_pos)[0, 1]
    assert tuple(frames[0, int(100 - start[1] * 10), int(start[0] * 10)]) == video.ROBOT
    assert (frames[-1] == video.TRAIL).all(-1).sum() > 0  # the path so far is drawn
    gif = tmp_path / "episode.gif"
    video.write_gif(str(gif), frames, fps=5)
    with Image.open(gif) as image:
        assert image.size == (100, 100) and image.n_frames == live
    strip = tmp_path / "strip.png"
    chosen = video.write_filmstrip(str(strip), frames, panels=4, gap=2)
    with Image.open(strip) as image:
        assert image.size == (4 * 100 + 3 * 2, 100) and chosen[0] == 0 and chosen[-1] == live - 1
