"""The three episode splits and their roles: training, validation and test.

- **train**: the episodes a learner plays, drawn from `TrainConfig.seed` by the trainer.
- **validation**: every design choice (planner tuning, ablations, presets, the trainer's
  end-of-run check, checkpoint choice) looks at these and only these.
- **test**: final reports only. `python -m jaxplan.evaluate` draws them only when asked
  with `--split test`, and every such run appends a line to the project's test log (`--test-log`),
  so the number of looks at the test split is on record.

Episode `i` of a scenario in a split has the key `fold_in(scenario_key(split, scenario), i)`:
the split's root, then the scenario's name, then the index, so each scenario's episodes are
their own stream and episode `i` is the same whatever the batch it runs in.
"""

from __future__ import annotations

import zlib

import jax

VALIDATION_SEED = 2_000_003
TEST_SEED = 604_246_687
"""Drawn on 2026-12-15 with `secrets.randbelow(2**31)`, after the earlier test root was retired."""

RETIRED_TEST_SEEDS = (3_000_017,)
"""Test roots that informed design choices and may never report a figure again (the test log names them)."""

SPLITS = {"validation": VALIDATION_SEED, "test": TEST_SEED}
EVALUATION_SPLITS = tuple(SPLITS)


def scenario_key(split: str, scenario: str) -> jax.Array:
    """The root key of `scenario`'s episodes in `split` ('validation' or 'test')."""
    if split not in SPLITS:
        raise ValueError(f"split must be one of {', '.join(SPLITS)}, got {split!r}")
    return jax.random.fold_in(jax.random.key(SPLITS[split]), zlib.crc32(scenario.encode()) & 0x7FFFFFFF)
