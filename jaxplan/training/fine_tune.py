"""A fine-tune (TrainConfig.init_params): a run's members start from another run's latest parameters."""

from __future__ import annotations

import os
from typing import Any

import jax
import numpy as np

from jaxplan.agents import Trainer
from jaxplan.agents.config import read_config
from jaxplan.training import run_folder


def initial_params(trainer: Trainer, run_dir: str, members: int) -> Any:
    """`run_dir`'s latest parameters, every member stacked, checked against `members` members of `trainer`'s
    network (TrainConfig.init_params); ValueError naming the field otherwise."""
    if not os.path.isfile(os.path.join(run_dir, "config.json")):
        raise ValueError(f"init_params: {run_dir} is not a run folder (no config.json)")
    source = read_config(run_dir)
    count = run_folder.member_count(run_dir, source)
    if count != members:
        raise ValueError(f"init_params: {run_dir} has {count} member(s), this run trains {members}")
    try:
        params, _, _ = run_folder.read_params(run_dir, trainer, members, source.params_ema > 0)
    except ValueError as error:
        raise ValueError(f"init_params: {run_dir}'s network differs from this run's (torso, head or image), or its "
                         f"parameters are unreadable; a fine-tune needs the same network ({error})") from error
    if not all(bool(np.all(np.isfinite(leaf))) for leaf in jax.tree.leaves(params)):
        raise ValueError(f"init_params: {run_dir} has non-finite parameters: the run diverged")
    return params


def start_from(trainer: Trainer, state: Any, run_dir: str) -> Any:
    """`state` (stacked over members) with its network's parameters, and their average and target where it keeps
    them, those of `run_dir`'s latest save, member for member, and a fresh optimiser state for them."""
    loaded = initial_params(trainer, run_dir, jax.tree.leaves(state.params)[0].shape[0])
    params = jax.tree.map(lambda new, old: jax.device_put(np.asarray(new, old.dtype), old.sharding), loaded,
                          state.params)
    opt_state = jax.tree.map(lambda new, old: jax.device_put(new, old.sharding),
                             jax.jit(jax.vmap(trainer.optimizer.init))(params), state.opt_state)
    same = {name: params for name in ("ema_params", "target_params") if getattr(state, name, None) is not None}
    return state.replace(params=params, opt_state=opt_state, **same)
