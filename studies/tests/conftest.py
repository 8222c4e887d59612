"""The studies' tests run under the suite's strict harness: strict dtype promotion (tests/conftest.py), warnings as
errors and typed keys (pyproject)."""

import jax

jax.config.update("jax_numpy_dtype_promotion", "strict")
