"""The README's custom-environment example runs exactly as printed, and stays under 40 lines."""

import pathlib
import re

import numpy as np

README = pathlib.Path(__file__).parent.parent / "README.md"


def _example() -> str:
    text = README.read_text()
    match = re.search(r"<!-- custom-env -->\s*```python\n(.*?)```", text, re.S)
    assert match, "README lost its custom-environment example"
    return match.group(1)


def test_custom_environment_example_runs():
    code = _example()
    assert len(code.strip().splitlines()) < 40
    namespace: dict = {}
    exec(compile(code, "README.md", "exec"), namespace)
    obs, state, reward = namespace["obs"], namespace["state"], namespace["reward"]
    assert obs.shape == (2 + 2 * 2,) and obs.dtype == np.float32
    assert np.isfinite(reward)
    # The pursuers moved toward the robot, at obstacle_speed_min for one step.
    params = namespace["env"].default_params
    start = namespace["first_state"]
    before = np.linalg.norm(start.obstacle_pos - start.robot_pos, axis=-1)
    after = np.linalg.norm(state.obstacle_pos - start.robot_pos, axis=-1)
    np.testing.assert_allclose(before - after, params.obstacle_speed_min * params.dt, atol=1e-5)
    assert namespace["batch_reward"].shape == (4,)
