"""A finished run's greedy policy: its config, network and parameters, from the run folder.

The parameters come from the params file written beside the latest checkpoint
(`jaxplan.checkpoint.save_params`), or from the checkpoint itself for runs older than those
files. `network` may set `conv_impl` and `compute_dtype`: every implementation and dtype has
the same parameter tree, so a policy trained with one runs with another.
"""

from __future__ import annotations

import dataclasses
import json
import os
import warnings
from typing import Any

import jax
import numpy as np

from jaxplan import checkpoint
from jaxplan.agents import Trainer, make_train
from jaxplan.config import TrainConfig, read_config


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
        return params_dir(self.run_dir, self.average)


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
    members = member_count(run_dir, config)
    if seed_index != ENSEMBLE and not (isinstance(seed_index, int) and 0 <= seed_index < members):
        raise ValueError(f"seed index must be in [0, {members}) or {ENSEMBLE!r} for {run_dir}, got {seed_index!r}")
    trainer = make_train(config)
    like = jax.eval_shape(trainer.network.init, jax.random.key(0), _example_obs(trainer))
    keeps_average = config.params_ema > 0
    if average and not keeps_average:
        raise ValueError(f"{run_dir} keeps no average of its parameters (its params_ema is 0)")
    use_average = keeps_average if average is None else average
    folder = params_dir(run_dir, use_average)
    ckpt_dir = os.path.join(run_dir, "checkpoints")
    stacked, problems = None, []
    saved = checkpoint.params_steps(folder)
    if at_step is not None and at_step not in saved:
        raise ValueError(f"{folder} has no params file of env step {at_step}; saved: {saved}")
    for step in [at_step] if at_step is not None else reversed(saved):  # the newest intact params file
        try:
            raw, meta = checkpoint.load_params(folder, step)
            stacked = _into(like, raw, seeds=members, source=f"{folder}/{step}.msgpack")
            break
        except ValueError as error:
            problems.append(str(error))
    if at_step is not None and stacked is None:
        raise ValueError(f"the params file of env step {at_step} is unreadable: {problems[0]}")
    if problems:
        warnings.warn(f"skipped unreadable params file(s): {'; '.join(problems)}", stacklevel=2)
    if stacked is None:  # no params file (older runs) or none intact: the checkpoints themselves
        if checkpoint.latest_step(ckpt_dir) is None:
            raise ValueError(f"no checkpoint in {ckpt_dir}")
        step, state, meta = checkpoint.restore_latest(
            ckpt_dir, jax.eval_shape(jax.vmap(trainer.init), jax.random.split(jax.random.key(0), members)))
        stacked = state.ema_params if use_average else state.params
    wall = meta.get("wall_s")
    params = jax.tree.map(lambda x: jax.numpy.asarray(x if seed_index == ENSEMBLE else x[seed_index]), stacked)
    if not all(bool(np.all(np.isfinite(leaf))) for leaf in jax.tree.leaves(params)):
        raise ValueError(f"{run_dir} (env step {step}, seed index {seed_index}) has non-finite parameters: "
                         "the run diverged")
    return RunPolicy(config, trainer, params, step, wall, run_dir, members, use_average)


def params_dir(run_dir: str, average: bool) -> str:
    """A run's folder of params files: the average's, or the last iterate's."""
    return os.path.join(run_dir, checkpoint.AVERAGE_FOLDER if average else checkpoint.PARAMS_FOLDER)


def member_count(run_dir: str, config: TrainConfig) -> int:
    """How many members the run's parameters stack: a sweep's folder (`jaxplan.sweep`, with its sweep.json)
    trains every setting's seeds, member = setting * num_seeds + seed; a run, its num_seeds."""
    path = os.path.join(run_dir, "sweep.json")
    if not os.path.isfile(path):
        return config.num_seeds
    try:
        with open(path) as f:
            return len(json.load(f)["members"])
    except (OSError, ValueError, KeyError, TypeError) as error:
        raise ValueError(f"{path} cannot be read as a sweep's members: {error}") from error


def _example_obs(trainer: Trainer) -> jax.ShapeDtypeStruct:
    space = trainer.env.observation_space(trainer.env_params)
    return jax.ShapeDtypeStruct((1, *space.shape), space.dtype)


def _into(like: Any, raw: Any, seeds: int, source: str) -> Any:
    """The params file's nested dicts as `like`'s tree, each leaf (seeds, *shape), checked."""
    def pick(path, target):
        node = raw
        for entry in path:
            name = str(checkpoint.path_name((entry,)))
            if not isinstance(node, dict) or name not in node:
                raise ValueError(f"{source}: no parameter {checkpoint.path_name(path)}")
            node = node[name]
        expected = (seeds, *target.shape)
        if np.shape(node) != expected:
            raise ValueError(f"{source}: parameter {checkpoint.path_name(path)} has shape {np.shape(node)}, "
                             f"expected {expected}")
        return np.asarray(node, target.dtype)

    return jax.tree_util.tree_map_with_path(pick, like)
