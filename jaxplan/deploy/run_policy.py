"""A finished run's greedy policy: its config, network and parameters, from the run folder.

The parameters come from the params file written beside the latest checkpoint
(`jaxplan.training.checkpoint.save_params`,
read by `jaxplan.training.run_folder.read_params`), or from the checkpoint itself for runs older than those
files. `network` may set `conv_impl` and `compute_dtype`: every implementation and dtype has
the same parameter tree, so a policy trained with one runs with another.
"""

from __future__ import annotations

import dataclasses
import os
from typing import Any

import jax
import numpy as np

from jaxplan.agents import Trainer, make_train
from jaxplan.agents.config import TrainConfig, read_config
from jaxplan.training import run_folder


@dataclasses.dataclass(frozen=True)
class RunPolicy:
    """`network.apply(params, obs)` gives Q values; `step` is the env step it was saved at."""

    config: TrainConfig
    trainer: Trainer
    params: Any
    step: int
    wall_s: float | None
    run_dir: str
    members: int  # seeds the run's files stack: num_seeds, or every setting's seeds in a sweep's folder
    average: bool  # the Polyak average was loaded (TrainConfig.params_ema), not the last iterate

    @property
    def params_dir(self) -> str:
        """The folder of the params files this policy's parameters come from."""
        return run_folder.params_dir(self.run_dir, self.average)


ENSEMBLE = "ensemble"
"""`load`'s seed index for every member at once: the params keep their leading (members,) axis."""


def load(run_dir: str, seed_index: int | str = 0, at_step: int | None = None, average: bool | None = None,
         **network: str) -> RunPolicy:
    """The greedy policy of `run_dir`'s latest save (or of its params file at env step `at_step`), for seed
    `seed_index` (every member stacked for ENSEMBLE); ValueError when the folder holds no run, no checkpoint,
    no such seed or no such step.

    A run that keeps a Polyak average of its parameters (`TrainConfig.params_ema`) plays the average
    (`params_ema/`); `average=False` loads its last iterate (`params/`) instead, `average=True` insists on
    the average."""
    if not os.path.isfile(os.path.join(run_dir, "config.json")):
        raise ValueError(f"{run_dir} is not a run folder (no config.json)")
    config = dataclasses.replace(read_config(run_dir), **network)
    members = run_folder.member_count(run_dir, config)
    if seed_index != ENSEMBLE and not (isinstance(seed_index, int) and 0 <= seed_index < members):
        raise ValueError(f"seed index must be in [0, {members}) or {ENSEMBLE!r} for {run_dir}, got {seed_index!r}")
    trainer = make_train(config)
    keeps_average = config.params_ema > 0
    if average and not keeps_average:
        raise ValueError(f"{run_dir} keeps no average of its parameters (its params_ema is 0)")
    use_average = keeps_average if average is None else average
    stacked, step, meta = run_folder.read_params(run_dir, trainer, members, use_average, at_step)
    wall = meta.get("wall_s")
    params = jax.tree.map(lambda x: jax.numpy.asarray(x if seed_index == ENSEMBLE else x[seed_index]), stacked)
    if not all(bool(np.all(np.isfinite(leaf))) for leaf in jax.tree.leaves(params)):
        raise ValueError(f"{run_dir} (env step {step}, seed index {seed_index}) has non-finite parameters: "
                         "the run diverged")
    return RunPolicy(config, trainer, params, step, wall, run_dir, members, use_average)
