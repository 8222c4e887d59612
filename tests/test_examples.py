"""Every script in examples/ runs to its end with --quick and prints its closing figure."""

import os
import subprocess
import sys

import pytest

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
EXAMPLES = os.path.join(ROOT, "examples")

# Each example and a line it prints at its end, carrying a real figure.
CLOSING_LINES = {
    "custom_environment.py": "reward sum over 8 envs",
    "train_in_python.py": "success rate: ",
    "sweep_with_vmap.py": "best learning rate ",
    "control_loop.py": "episode ended after ",
    "gymnasium_and_gymnax.py": "legacy-step reward over ",
}


def test_every_example_is_tested():
    assert sorted(name for name in os.listdir(EXAMPLES) if name.endswith(".py")) == sorted(CLOSING_LINES)


@pytest.mark.slow
@pytest.mark.parametrize("name", sorted(CLOSING_LINES))
def test_example_runs_quick(name):
    # conftest's XLA flags and compilation cache reach the subprocess through os.environ.
    env = {**os.environ, "JAX_PLATFORMS": "cpu"}
    result = subprocess.run([sys.executable, os.path.join(EXAMPLES, name), "--quick"], cwd=ROOT, env=env,
                            capture_output=True, text=True, timeout=300)
    assert result.returncode == 0, f"{name} failed:\n{result.stdout[-2000:]}\n{result.stderr[-4000:]}"
    assert any(line.startswith(CLOSING_LINES[name]) for line in result.stdout.splitlines()), result.stdout[-2000:]
