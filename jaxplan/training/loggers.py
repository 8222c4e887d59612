"""Metric writers beside the run's metrics.jsonl and metrics.csv: TensorBoard and Weights & Biases.

Both are optional (`pip install jaxplan[tensorboard]`, `jaxplan[wandb]`) and off by default;
`python -m jaxplan.train --log tensorboard,wandb` turns them on. Each gets every metrics row as
it is written (one row per seed and chunk), tagged by seed, with env steps as the x axis.
TensorBoard's event files go to `RUN_DIR/tensorboard/`; W&B runs offline unless WANDB_MODE says
otherwise (`wandb sync RUN_DIR/wandb/offline-run-*` uploads later), so no network is needed.
"""

from __future__ import annotations

import importlib.util
import math
import os
from typing import Any, Protocol

KINDS = ("tensorboard", "wandb")
SKIP = ("env_steps", "seed")  # the axis and the tag, not scalars


class Writer(Protocol):
    def write(self, rows: list[dict]) -> None: ...
    def close(self) -> None: ...


def _scalars(row: dict) -> dict[str, float]:
    return {k: float(v) for k, v in row.items() if k not in SKIP and isinstance(v, int | float) and math.isfinite(v)}


class TensorBoardWriter:
    """Event files through tensorboardX (no TensorFlow needed)."""

    def __init__(self, run_dir: str):
        from tensorboardX import SummaryWriter

        self._writer = SummaryWriter(logdir=os.path.join(run_dir, "tensorboard"))

    def write(self, rows: list[dict]) -> None:
        for row in rows:
            for name, value in _scalars(row).items():
                self._writer.add_scalar(f"seed_{row['seed']}/{name}", value, global_step=row["env_steps"])
        self._writer.flush()

    def close(self) -> None:
        self._writer.close()


class WandbWriter:
    """A W&B run named after the run folder, its config the TrainConfig; offline by default."""

    def __init__(self, run_dir: str, config: dict):
        import wandb

        self._run = wandb.init(project=os.environ.get("WANDB_PROJECT", "jaxplan"), dir=run_dir, config=config,
                               name=os.path.basename(os.path.normpath(run_dir)),
                               mode=os.environ.get("WANDB_MODE", "offline"), reinit="create_new")

    def write(self, rows: list[dict]) -> None:
        for row in rows:
            self._run.log({f"seed_{row['seed']}/{k}": v for k, v in _scalars(row).items()} |
                          {"env_steps": row["env_steps"]})

    def close(self) -> None:
        self._run.finish()


def parse_kinds(text: str) -> tuple[str, ...]:
    """`--log`'s comma-separated writers; ValueError naming the allowed ones."""
    kinds = tuple(k for k in text.split(",") if k)
    unknown = sorted(set(kinds) - set(KINDS))
    if unknown:
        raise ValueError(f"--log takes a comma-separated subset of {', '.join(KINDS)}, got {unknown}")
    for kind, module in (("tensorboard", "tensorboardX"), ("wandb", "wandb")):
        if kind in kinds and importlib.util.find_spec(module) is None:
            raise ValueError(f"--log {kind} needs {module}: pip install 'jaxplan[{kind}]'")
    return kinds


def make_writers(kinds: tuple[str, ...], run_dir: str, config: dict[str, Any]) -> list[Writer]:
    os.makedirs(run_dir, exist_ok=True)
    return [TensorBoardWriter(run_dir) if kind == "tensorboard" else WandbWriter(run_dir, config) for kind in kinds]
