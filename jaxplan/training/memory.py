"""Sizing a run before anything is allocated: its state's bytes against the device's memory."""

from __future__ import annotations

import os

import jax
import numpy as np
from jax.sharding import Mesh

from jaxplan.agents import Trainer, seed_keys
from jaxplan.agents.config import TrainConfig
from jaxplan.training import distributed


def available_memory(device: jax.Device) -> int:
    """Bytes the run's state may use on `device`: its memory limit on an accelerator, the host's RAM on CPU."""
    stats = device.memory_stats() if device.platform != "cpu" else None
    if stats and "bytes_limit" in stats:
        return int(stats["bytes_limit"])
    return os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES")


def check_memory(trainer: Trainer, config: TrainConfig, mesh: Mesh) -> None:
    """ValueError naming the fields that size the run when its state (replay or rollout, network,
    optimiser, envs; every seed) would not fit in 80% of one device's share: estimated from shapes
    with `jax.eval_shape`, before anything is allocated."""
    keys = np.asarray(jax.random.key_data(seed_keys(config)))  # as train() passes them: one trace serves both
    shapes = jax.eval_shape(distributed.member_init(trainer, False), keys, None)
    total = sum(leaf.size * leaf.dtype.itemsize for leaf in jax.tree.leaves(shapes)
                if not jax.dtypes.issubdtype(leaf.dtype, jax.dtypes.prng_key))
    per_device = total / mesh.size  # per-env leaves split, the rest replicated: a lower bound, close for replay
    limit = 0.8 * available_memory(mesh.devices.flat[0])
    if per_device > limit:
        sizes = ("buffer_size, num_envs and num_seeds" if config.algorithm == "dqn" else
                 "num_envs, rollout_steps and num_seeds")
        raise ValueError(f"TrainConfig.{sizes.split(',')[0]} is too large: the run's state needs about "
                         f"{per_device / 2**30:.1f} GiB per device ({sizes} size it), more than 80% of the "
                         f"{limit / 0.8 / 2**30:.1f} GiB this device has")
