"""The trainer over devices and hosts with JAX's own runtime: a mesh, the state's shardings, the sharded chunk.

Data parallelism inside the one scan: every per-env array of the run's state (environments,
observations, episode tallies, the DQN's replay) is split along its env axis over the mesh axis
`data`; parameters, optimiser state and counters are replicated. Each device runs the learner's
own code on its block of envs under `jax.shard_map`, with `Shards` telling that code where the
block and the whole differ (`jaxplan.agents.shards`): batches are gathered from every block and
gradients averaged by the compiled program. Sizes stay global: `num_envs` and the batch are the
whole run's, split evenly. One device is a mesh of one and the learner's own program, with no
collectives and no shard_map.

Several hosts join one runtime through `jax.distributed.initialize` (`initialize` below);
`jax.devices()` then lists every host's devices, and the mesh spans them all.
"""

from __future__ import annotations

import functools
from collections.abc import Callable
from typing import Any

import jax
import numpy as np
from jax.sharding import Mesh, NamedSharding
from jax.sharding import PartitionSpec as P

from jaxplan.agents import Shards, Trainer, make_train
from jaxplan.agents.config import TrainConfig
from jaxplan.agents.shards import ONE_BLOCK
from jaxplan.training import checkpoint, program_cache

DATA = "data"
PER_ENV = ("env_state", "obs", "episode_return", "episode_length", "replay/items")
"""Paths in a learner's TrainState whose leaves have the env axis first: these are split."""


def initialize(coordinator: str | None, num_processes: int | None, process_id: int | None) -> None:
    """Join this process to a multi-host runtime. With no coordinator, JAX reads the cluster's own
    settings (SLURM, or JAX_COORDINATOR_ADDRESS and friends); on CPUs the collectives go over Gloo."""
    # Before any backend starts (asking which one would start it); it only concerns CPU devices.
    jax.config.update("jax_cpu_collectives_implementation", "gloo")
    jax.distributed.initialize(coordinator_address=coordinator, num_processes=num_processes, process_id=process_id)


def make_mesh(devices: int | None = None) -> Mesh:
    """A 1-D mesh over the first `devices` of every device JAX sees (all of them when None)."""
    available = jax.devices()
    count = len(available) if devices is None else devices
    if not isinstance(count, int) or not 1 <= count <= len(available):
        raise ValueError(f"--devices must be in [1, {len(available)}] (the devices JAX sees), got {devices!r}")
    if count % jax.process_count():
        raise ValueError(f"--devices must be a multiple of the process count ({jax.process_count()}), got {count}")
    per_process = count // jax.process_count()
    chosen = [d for p in range(jax.process_count()) for d in
              [d for d in available if d.process_index == p][:per_process]]
    return Mesh(np.array(chosen), (DATA,))


def sharded_trainer(config: TrainConfig, mesh: Mesh, env: Any = None, env_params: Any = None) -> Trainer:
    """The config's learner, its envs split over the mesh's data axis (ValueError if they do not
    divide). On a mesh of one device, one block: the plain program, with no collectives."""
    if env is None and env_params is None:
        try:
            return _config_trainer(config, mesh)
        except TypeError:  # a config holding a list somewhere is not hashable: a trainer of its own
            pass
    return make_train(config, env, env_params, Shards(DATA, mesh.size) if mesh.size > 1 else ONE_BLOCK)


@functools.lru_cache(maxsize=8)
def _config_trainer(config: TrainConfig, mesh: Mesh) -> Trainer:
    """One trainer per config and mesh in a process: a second run of the same config (a resume, a test, a notebook)
    reuses the programs traced for the first (`sharded_run`, `member_init`) instead of tracing them again."""
    return make_train(config, None, None, Shards(DATA, mesh.size) if mesh.size > 1 else ONE_BLOCK)


def state_specs(state: Any, member_axis: bool = True) -> Any:
    """A PartitionSpec per leaf: per-env leaves split along their env axis (after the members'
    axis when `member_axis`), every other leaf replicated."""
    lead = (None,) if member_axis else ()

    def spec(path, leaf):
        name = checkpoint.path_name(path)
        return P(*lead, DATA) if any(name == f or name.startswith(f + "/") for f in PER_ENV) else P()

    return jax.tree_util.tree_map_with_path(spec, state)


def shardings(mesh: Mesh, specs: Any) -> Any:
    return jax.tree.map(lambda s: NamedSharding(mesh, s), specs, is_leaf=lambda x: isinstance(x, P))


def member_init(trainer: Trainer, with_hypers: bool) -> Callable[[jax.Array, Any], Any]:
    """`(raw keys, hypers) -> state` of every member, one function object per trainer: JAX caches a trace
    per function, so the CLI's memory check (`jaxplan.training.memory.check_memory`) and `sharded_init` trace the
    init once between them (1 to 2 s of tracing for a tiny run)."""
    # In the instance's __dict__, beside the frozen dataclass's fields: not a field, so not in its eq or repr.
    inits = trainer.__dict__.setdefault("_member_inits", {})
    if with_hypers not in inits:
        inits[with_hypers] = jax.vmap(lambda key, hyper: trainer.init(jax.random.wrap_key_data(key), hyper),
                                      in_axes=(0, 0 if with_hypers else None))
    return inits[with_hypers]


def sharded_init(trainer: Trainer, mesh: Mesh, keys: jax.Array, hypers: Any = None) -> Any:
    """The members' initial state, one per raw key (`jax.random.key_data`), placed on the mesh as
    `state_specs` says."""
    init = member_init(trainer, hypers is not None)
    specs = state_specs(jax.eval_shape(init, keys, hypers))
    program = jax.jit(init, out_shardings=shardings(mesh, specs)).lower(keys, hypers)
    return program_cache.compile(program)(keys, hypers)


def abstract_init(trainer: Trainer, mesh: Mesh, keys: jax.Array, hypers: Any = None) -> Any:
    """`sharded_init`'s state as shapes, dtypes and shardings, nothing allocated: what a program compiles for."""
    shapes = jax.eval_shape(member_init(trainer, hypers is not None), keys, hypers)
    return jax.tree.map(lambda leaf, sharding: jax.ShapeDtypeStruct(leaf.shape, leaf.dtype, sharding=sharding),
                        shapes, shardings(mesh, state_specs(shapes)))


def sharded_run(trainer: Trainer, mesh: Mesh, state: Any, num_iterations: int, with_hypers: bool):
    """`run(state, first_iteration, hypers) -> (state, metrics)`: `num_iterations` vectorised
    steps of every member, each device on its block of envs; metrics are the whole run's."""
    runs = trainer.__dict__.setdefault("_runs", {})  # beside the frozen fields, as member_init's cache
    key = (mesh, num_iterations, with_hypers)
    if key not in runs:
        runs[key] = _sharded_run(trainer, mesh, state, num_iterations, with_hypers)
    return runs[key]


def _sharded_run(trainer: Trainer, mesh: Mesh, state: Any, num_iterations: int, with_hypers: bool):
    member_axis = 0 if with_hypers else None
    body = jax.vmap(lambda s, first, hyper: trainer.run(s, first, num_iterations, hyper),
                    in_axes=(0, None, member_axis))
    if trainer.shards.axis is None:  # one device: the learner's own program
        return jax.jit(body, donate_argnums=0)
    specs = state_specs(state)
    return jax.jit(jax.shard_map(body, mesh=mesh, in_specs=(specs, P(), P()), out_specs=(specs, P())),
                   donate_argnums=0)


def to_host(tree: Any) -> Any:
    """NumPy copies of replicated arrays (metrics, parameters), readable on every process."""
    return jax.tree.map(lambda x: np.asarray(x.addressable_data(0)) if isinstance(x, jax.Array) else x, tree)


def any_process(flag: bool) -> bool:
    """`flag` of any process (every process must call it; only a single process skips the exchange)."""
    if jax.process_count() == 1:
        return flag
    from jax.experimental import multihost_utils

    return bool(np.max(multihost_utils.process_allgather(np.int32(flag))))
