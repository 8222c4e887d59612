"""A strict harness: strict dtype promotion, typed keys, warnings as errors (pyproject).

Rank promotion stays allowed: the geometry broadcasts points (2,) against point sets
(N, 2) on purpose, everywhere.
"""

import os
import shutil
import tempfile

import jax
import pytest

jax.config.update("jax_numpy_dtype_promotion", "strict")

# Compiling dominates this suite's time on a 2-core CPU, and many tests build fresh jit wrappers of
# the same program (each CLI run, each rollout of the same env and policy). XLA's persistent cache,
# in a folder that lives for this run only, compiles each program once. The first process of the run
# (pytest itself, or xdist's controller) makes the folder; its workers and subprocesses inherit it
# through the environment; the maker removes it at the end.
# Compiling dominates this suite, and its programs are tiny: XLA's cheapest code generation halves the
# compile time of the heaviest tests and costs their runs little, and the CPU backend's older (non-MLIR)
# fusion emitters halve it again (a tiny DQN's train program: 34 s to 16 s). Set before any backend starts;
# workers and subprocesses inherit it.
os.environ["XLA_FLAGS"] = " ".join([os.environ.get("XLA_FLAGS", ""), "--xla_backend_optimization_level=0",
                                    "--xla_cpu_use_fusion_emitters=false"]).strip()
_OWNS_CACHE = "JAXPLAN_TEST_XLA_CACHE" not in os.environ
if _OWNS_CACHE:
    os.environ["JAXPLAN_TEST_XLA_CACHE"] = tempfile.mkdtemp(prefix="jaxplan-test-xla-")
os.environ["JAX_COMPILATION_CACHE_DIR"] = os.environ["JAXPLAN_TEST_XLA_CACHE"]
jax.config.update("jax_compilation_cache_dir", os.environ["JAXPLAN_TEST_XLA_CACHE"])
jax.config.update("jax_persistent_cache_min_compile_time_secs", 0.0)
jax.config.update("jax_persistent_cache_min_entry_size_bytes", 0)


def pytest_sessionfinish(session):
    if _OWNS_CACHE:
        shutil.rmtree(os.environ["JAXPLAN_TEST_XLA_CACHE"], ignore_errors=True)


import functools  # noqa: E402

import numpy as np  # noqa: E402

import jaxplan  # noqa: E402
from jaxplan.evaluation import rollouts, splits  # noqa: E402


@functools.cache
def _reset_fn(name: str, episodes: int):
    env, params = jaxplan.make(name)
    return jax.jit(lambda key: rollouts._reset(env, params, key, episodes)[0])


@functools.cache
def _reset_episodes(name: str, split: str = "validation", episodes: int = 2000):
    return jax.tree.map(np.asarray, _reset_fn(name, episodes)(splits.scenario_key(split, name)))


@pytest.fixture(scope="session")
def reset_episodes():
    """`(name, split="validation", episodes=2000) -> EnvState` of numpy arrays: the first states of a
    split's episodes, as `jaxplan.evaluate` draws them; one compile per scenario serves every test."""
    return _reset_episodes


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
    from jaxplan.cli import train as train_cli

    run_dir = str(tmp_path_factory.mktemp("run"))
    assert train_cli.main(TINY_RUN + ["--run-dir", run_dir, "--log", "tensorboard"]) == 0
    return run_dir


TINY_PQN_RUN = ["--algorithm", "pqn", "--num-envs", "4", "--rollout-steps", "4", "--num-minibatches", "2",
                "--total-env-steps", "48", "--log-every", "16", "--checkpoint-every", "16", "--layer-norm",
                "--conv-features", "4,4,4", "--hidden", "8", "--eval-episodes", "8",
                "--params-ema", "0.5",  # the average is checkpointed, saved and resumed too
                "--env-param", "pixel_size=0.12",  # an image of its own, which evaluation must draw,
                "--env-param", "sensing_tracker=1",  # drawn from its world's own tracker, which checkpoints carry,
                "--env-param", "time_weight=0.5"]  # and a reward of its own, which evaluation leaves to the task


@pytest.fixture(scope="session")
def finished_pqn_run(tmp_path_factory):
    """The same for PQN, through the same CLI."""
    from jaxplan.cli import train as train_cli

    run_dir = str(tmp_path_factory.mktemp("pqn_run"))
    assert train_cli.main(TINY_PQN_RUN + ["--run-dir", run_dir]) == 0
    return run_dir
