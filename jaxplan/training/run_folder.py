"""The rules of a run folder: where a run goes, that a folder holds one run, and the config it started with."""

from __future__ import annotations

import dataclasses
import json
import os
import shutil
import time
from typing import Any

import jax
import numpy as np

from jaxplan.agents.config import TrainConfig
from jaxplan.training import checkpoint


def default_run_dir(config: TrainConfig, root: str = "runs") -> str:
    """`config.run_dir`, or `<root>/<env>-<time>` when it is empty."""
    return config.run_dir or os.path.join(root, f"{config.env}-{time.strftime('%Y%m%d-%H%M%S')}")


LOCK = ".lock"
"""The file in a run folder that its one writer holds locked (`hold`)."""


class Held:
    """An exclusive lock on a run folder, held while this object lives (or until `release`); the OS lets go of
    it when the process dies, however it dies, so a killed run never blocks the next."""

    def __init__(self, run_dir: str):
        import fcntl

        os.makedirs(run_dir, exist_ok=True)
        self.path = os.path.join(run_dir, LOCK)
        self._file = open(self.path, "a+")  # noqa: SIM115 -- held open for the run's life
        try:
            fcntl.flock(self._file, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            self._file.seek(0)
            holder = self._file.read().strip() or "unknown"
            self._file.close()
            raise ValueError(f"{run_dir} is being written by another run (process {holder}, which holds {self.path});"
                             " wait for it to end, or give another --run-dir") from None
        self._file.seek(0)
        self._file.truncate()
        self._file.write(str(os.getpid()))
        self._file.flush()

    def release(self) -> None:
        self._file.close()


def hold(run_dir: str) -> Held:
    """The one-writer lock of `run_dir` (made if new); ValueError naming the holder's process if another has it."""
    if os.path.exists(run_dir) and not os.path.isdir(run_dir):
        raise ValueError(f"--run-dir {run_dir} is a file, not a folder")
    return Held(run_dir)


def check_new_run_dir(run_dir: str, overwrite: bool, remove: bool = True) -> None:
    """ValueError unless `run_dir` is new or empty (its lock aside): a second run into a run's folder would mix the
    two. With `overwrite`, a previous run's folder (it has a config.json) is emptied first, its lock kept (unless
    `remove` is False: only checked, for a check before the folder's lock is held); any other folder is refused."""
    if os.path.exists(run_dir) and not os.path.isdir(run_dir):
        raise ValueError(f"--run-dir {run_dir} is a file, not a folder")
    entries = [name for name in os.listdir(run_dir) if name != LOCK] if os.path.isdir(run_dir) else []
    if not entries:
        return
    if not overwrite:
        raise ValueError(f"--run-dir {run_dir} is not empty: continue it with --resume {run_dir}, or replace it "
                         "with --overwrite")
    if not os.path.isfile(os.path.join(run_dir, "config.json")):
        raise ValueError(f"--overwrite: {run_dir} holds no run (no config.json); refusing to delete it")
    if not remove:
        return
    for name in entries:
        path = os.path.join(run_dir, name)
        shutil.rmtree(path) if os.path.isdir(path) and not os.path.islink(path) else os.remove(path)


def write_config(run_dir: str, config: TrainConfig) -> None:
    """Make a new run folder and record the config it starts with (what `--resume` reads)."""
    os.makedirs(run_dir, exist_ok=True)
    text = json.dumps(dataclasses.asdict(config), indent=2)
    checkpoint.write_atomic(os.path.join(run_dir, "config.json"), text.encode())


def forget_new_run(run_dir: str) -> None:
    """A new run that never started (refused before its first chunk) leaves its folder empty again: its config.json
    and a sweep's sweep.json removed, so the same --run-dir can be given again."""
    for name in ("config.json", "sweep.json"):
        if os.path.isfile(os.path.join(run_dir, name)):
            os.remove(os.path.join(run_dir, name))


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


def example_obs(trainer: Any) -> jax.ShapeDtypeStruct:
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

def read_params(run_dir: str, trainer: Any, members: int, average: bool, at_step: int | None = None
                ) -> tuple[Any, int, dict]:
    """(parameters stacked over `members`, env step, save metadata) of the params file of `run_dir`'s newest
    complete checkpoint step (or of env step `at_step`), shaped as `trainer`'s network; a folder of params files
    alone (a packaged policy) gives its newest; runs older than params files read the checkpoint itself.
    `average` reads the Polyak average's folder. ValueError (one line) naming what is missing or damaged: an
    older step is never used in place of the newest complete one."""
    like = jax.eval_shape(trainer.network.init, jax.random.key(0), example_obs(trainer))
    folder = params_dir(run_dir, average)
    ckpt_dir = os.path.join(run_dir, "checkpoints")
    if at_step is not None:
        if at_step not in checkpoint.params_steps(folder):
            raise ValueError(f"{folder} has no params file of env step {at_step}; saved: "
                             f"{checkpoint.params_steps(folder)}")
        try:
            raw, meta = checkpoint.load_params(folder, at_step)
        except ValueError as error:
            raise ValueError(f"the params file of env step {at_step} is unreadable: {error}") from None
        return _into(like, raw, seeds=members, source=f"{folder}/{at_step}.msgpack"), at_step, meta
    step = checkpoint.latest_step(ckpt_dir)
    if step is None:
        incomplete = checkpoint.incomplete_steps(ckpt_dir)
        if incomplete:
            raise ValueError(f"{ckpt_dir} has no complete checkpoint (step {incomplete[-1]} has no digest: the run "
                             f"stopped while writing it); continue the run with --resume {run_dir}")
        saved = checkpoint.params_steps(folder)
        if not saved:
            raise ValueError(f"no checkpoint in {ckpt_dir} and no params file in {folder}")
        step = saved[-1]  # a folder of params files alone
    elif not os.path.isdir(folder):  # a run older than params files: the checkpoint itself
        step, state, meta = checkpoint.restore_latest(
            ckpt_dir, jax.eval_shape(jax.vmap(trainer.init), jax.random.split(jax.random.key(0), members)))
        return (state.ema_params if average else state.params), step, meta
    try:
        raw, meta = checkpoint.load_params(folder, step)
    except ValueError as error:
        raise ValueError(f"{error}; it belongs to step {step}, the run's newest complete checkpoint, which "
                         f"`jaxplan train --resume {run_dir}` writes it again from") from None
    return _into(like, raw, seeds=members, source=f"{folder}/{step}.msgpack"), step, meta
