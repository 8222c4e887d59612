"""A strict harness: strict dtype promotion, typed keys, warnings as errors (pyproject).

Rank promotion stays allowed: the geometry broadcasts points (2,) against point sets
(N, 2) on purpose, everywhere.
"""

import jax
import pytest

jax.config.update("jax_numpy_dtype_promotion", "strict")

import jaxplan  # noqa: E402


@pytest.fixture(scope="session")
def crossing():
    """The default crossing environment and params, shared so compiles are reused."""
    return jaxplan.make("crossing")


@pytest.fixture(scope="session")
def jitted(crossing):
    env, _ = crossing
    return jax.jit(env.reset), jax.jit(env.step)


TINY_RUN = ["--num-envs", "4", "--total-env-steps", "96", "--log-every", "32", "--checkpoint-every", "32",
            "--learning-starts", "16", "--buffer-size", "64", "--batch-size", "8", "--conv-features", "4,4,4",
            "--hidden", "8", "--eval-episodes", "8"]


@pytest.fixture(scope="session")
def finished_run(tmp_path_factory):
    """A tiny finished `python -m jaxplan.train` run folder, shared by the CLI tests."""
    from jaxplan import train

    run_dir = str(tmp_path_factory.mktemp("run"))
    assert train.main(TINY_RUN + ["--run-dir", run_dir]) == 0
    return run_dir
