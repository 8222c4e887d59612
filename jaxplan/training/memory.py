"""Sizing a run before anything is allocated: its state's bytes, then its compiled chunk's, against the device's memory.

Two checks: `check_memory` sizes the run's state from shapes alone (before a program is compiled, so the
command line can refuse in a second); `check_program` reads the compiled chunk's own memory analysis (its
arguments, outputs and every temporary buffer XLA allocates, e.g. the images of every env drawn at once), the
training loop's check before the state is allocated or the first chunk runs."""

from __future__ import annotations

import os
from typing import Any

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


# Which fields size each part of a learner's state (its top-level fields), for the message naming the culprit.
SIZED_BY = {"replay": "buffer_size, num_envs and num_seeds", "params": "hidden and conv_features",
            "target_params": "hidden and conv_features", "opt_state": "hidden and conv_features",
            "ema_params": "hidden and conv_features"}


def check_memory(trainer: Trainer, config: TrainConfig, mesh: Mesh) -> None:
    """TooLarge (a ValueError) naming the fields that size the run when its state (replay or rollout, network,
    optimiser, envs; every seed) would not fit in 80% of one device's share: estimated from shapes
    with `jax.eval_shape`, before anything is allocated. The fields named are those of the state's largest part."""
    keys = np.asarray(jax.random.key_data(seed_keys(config)))  # as train() passes them: one trace serves both
    shapes = jax.eval_shape(distributed.member_init(trainer, False), keys, None)
    parts: dict[str, int] = {}
    for path, leaf in jax.tree_util.tree_flatten_with_path(shapes)[0]:
        if not jax.dtypes.issubdtype(leaf.dtype, jax.dtypes.prng_key):
            part = str(getattr(path[0], "name", path[0]))
            parts[part] = parts.get(part, 0) + leaf.size * leaf.dtype.itemsize
    per_device = sum(parts.values()) / mesh.size  # per-env leaves split, the rest replicated: a lower bound
    limit = 0.8 * available_memory(mesh.devices.flat[0])
    if per_device > limit:
        largest = max(parts, key=parts.get)
        sizes = SIZED_BY.get(largest, "num_envs and num_seeds")
        raise TooLarge(f"TrainConfig.{sizes.split(' ')[0].rstrip(',')} is too large: the run's state needs about "
                       f"{per_device / 2**30:.1f} GiB per device ({parts[largest] / 2**30:.1f} GiB of it in its "
                       f"{largest}, which {sizes} size), more than 80% of the {limit / 0.8 / 2**30:.1f} GiB this "
                       "device has")


def _sizes(config: TrainConfig) -> str:
    return ("buffer_size, num_envs and num_seeds" if config.algorithm == "dqn" else
            "num_envs, rollout_steps and num_seeds")


def program_bytes(compiled: Any) -> tuple[int, int] | None:
    """(bytes a compiled program needs per device, of which temporaries) from XLA's memory analysis: its
    arguments and outputs (donated ones counted once) and its temporaries; None where the backend gives none."""
    try:
        stats = compiled.memory_analysis()
    except (NotImplementedError, RuntimeError):  # backends without the analysis
        return None
    if stats is None:
        return None
    temp = int(stats.temp_size_in_bytes)
    return (int(stats.argument_size_in_bytes) + int(stats.output_size_in_bytes) - int(stats.alias_size_in_bytes)
            + temp, temp)


def check_program(compiled: Any, config: TrainConfig, mesh: Mesh) -> None:
    """`TooLarge` (a ValueError) naming the fields that size the run when its compiled chunk would not fit in 80%
    of one device's memory."""
    sizes = program_bytes(compiled)
    if sizes is None:
        return
    need, temp = sizes
    limit = 0.8 * available_memory(mesh.devices.flat[0])
    if need > limit:
        field = "num_envs" if temp > need / 2 else _sizes(config).split(",")[0]
        raise TooLarge(f"TrainConfig.{field} is too large: a chunk of the training program needs about "
                       f"{need / 2**30:.1f} GiB per device ({temp / 2**30:.1f} GiB of it temporaries, which num_envs "
                       f"sizes; the state, which {_sizes(config)} size), more than 80% of the "
                       f"{limit / 0.8 / 2**30:.1f} GiB this device has")


class TooLarge(ValueError):
    """The run would not fit in the device's memory; nothing of it has run."""
