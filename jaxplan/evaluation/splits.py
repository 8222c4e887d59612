"""The three episode splits and their roles: training, validation and test.

- **train**: the episodes a learner plays, drawn from `TrainConfig.seed` by the trainer.
- **validation**: every design choice (planner tuning, ablations, presets, the trainer's
  end-of-run check, checkpoint choice) looks at these and only these.
- **test**: `python -m jaxplan.evaluate` draws them only when asked with `--split test`, and every
  such run appends a line to the project's test log (`--test-log`), so the number of looks at the
  test split is on record. Its current root was read while the sensing study was designed: its figures
  are development figures, and no claim rests on it any more.
- **sealed**: a one-time final look, `sealed:<commit>`: its root is derived from the commit of the
  look's plan (`sealed_root`), so nobody can have seen its episodes before the plan was fixed.

Episode `i` of a scenario in a split has the key `fold_in(scenario_key(split, scenario), i)`:
the split's root, then the scenario's name, then the index, so each scenario's episodes are
their own stream and episode `i` is the same whatever the batch it runs in.
"""

from __future__ import annotations

import hashlib
import re
import zlib

import jax

VALIDATION_SEED = 2_000_003
TEST_SEED = 604_246_687
"""Drawn on 2026-12-15 with `secrets.randbelow(2**31)`, after the earlier test root was retired."""

RETIRED_TEST_SEEDS = (3_000_017,)
"""Test roots that informed design choices and may never report a figure again (the test log names them)."""

SPLITS = {"validation": VALIDATION_SEED, "test": TEST_SEED}
EVALUATION_SPLITS = tuple(SPLITS)
SEALED = "sealed:"
"""A sealed look's split is named `sealed:<its plan's commit>`."""


def sealed_root(commit: str) -> int:
    """The root of a sealed look's episodes: from the SHA-256 of its plan's commit (40 hex digits), below
    2**31 and never a held-out root of another split."""
    if not re.fullmatch(r"[0-9a-f]{40}", commit):
        raise ValueError(f"a sealed look's plan commit must be 40 lowercase hex digits, got {commit!r}")
    root = int.from_bytes(hashlib.sha256(f"jaxplan sealed look {commit}".encode()).digest()[:8], "big") % 2**31
    while root in (VALIDATION_SEED, TEST_SEED, *RETIRED_TEST_SEEDS):  # never in practice; stepped past if so
        root = (root + 1) % 2**31
    return root


def root(split: str) -> int:
    """The root seed of `split`: 'validation', 'test' or 'sealed:<plan commit>'."""
    if split in SPLITS:
        return SPLITS[split]
    if split.startswith(SEALED):
        return sealed_root(split[len(SEALED):])
    raise ValueError(f"split must be one of {', '.join(SPLITS)} or {SEALED}<plan commit>, got {split!r}")


def scenario_key(split: str, scenario: str) -> jax.Array:
    """The root key of `scenario`'s episodes in `split` ('validation', 'test' or 'sealed:<plan commit>')."""
    return jax.random.fold_in(jax.random.key(root(split)), zlib.crc32(scenario.encode()) & 0x7FFFFFFF)
