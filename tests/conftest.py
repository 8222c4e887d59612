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
