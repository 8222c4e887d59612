"""The training loop: a run's compiled scan in chunks, with progress, metrics, checkpoints and its end-of-run check.

The compiled scan runs in chunks of `log_every` env steps; between chunks the host
prints progress, appends metrics and writes checkpoints. Nothing impure runs inside.
`python -m jaxplan.train` (`jaxplan.cli.train`) is its command line.
"""

from __future__ import annotations

import dataclasses
import json
import os
import sys
import time
from typing import Any

import jax
import jax.numpy as jnp
import numpy as np
from jax.sharding import Mesh

from jaxplan import provenance
from jaxplan.agents import Trainer, seed_keys
from jaxplan.agents.common import Hyperparams
from jaxplan.agents.config import TrainConfig
from jaxplan.evaluation import splits
from jaxplan.training import checkpoint, distributed, loggers
from jaxplan.training.fine_tune import start_from
from jaxplan.training.metrics import chunk_rows, mean_over_seeds, read_metrics, write_metrics
from jaxplan.training.progress import Progress
from jaxplan.training.validation import evaluate_policy


def params_folders(state: Any) -> dict[str, Any]:
    """The parameters a run saves beside each checkpoint, by folder: `params/` the last iterate, and
    `params_ema/` the average the greedy policy plays where the run keeps one (TrainConfig.params_ema)."""
    average = getattr(state, "ema_params", None)
    return {checkpoint.PARAMS_FOLDER: state.params,
            **({checkpoint.AVERAGE_FOLDER: average} if average is not None else {})}


class Diverged(RuntimeError):
    """Non-finite loss or parameters after a chunk: the run stops before saving it."""


@jax.jit
def _all_finite(tree: Any) -> jax.Array:
    """One bool, reduced on the device: every leaf of `tree` finite."""
    return jnp.all(jnp.stack([jnp.all(jnp.isfinite(leaf)) for leaf in jax.tree.leaves(tree)]))


def _check_finite(state: Any, rows: list[dict], env_steps: int, ckpt_dir: str) -> None:
    """Diverged, naming the env step and the last good checkpoint, unless the chunk's losses and the
    parameters after it are all finite."""
    losses_ok = all(r["loss"] is None or np.isfinite(r["loss"]) for r in rows)
    if losses_ok and bool(distributed.to_host(_all_finite(state.params))):
        return
    last = checkpoint.latest_step(ckpt_dir)
    kept = f"the last good checkpoint is {ckpt_dir}/{last}" if last is not None else "no checkpoint was written"
    raise Diverged(f"training diverged in the chunk ending at env step {env_steps} (non-finite loss or parameters, "
                   f"not saved); {kept}; lower --learning-rate or --max-grad-norm")


def train(config: TrainConfig, run_dir: str, resume: bool = False, trainer: Trainer | None = None,
          keys: jax.Array | None = None, hypers: Hyperparams | None = None, mesh: Mesh | None = None,
          log: tuple[str, ...] = (), stop_on_divergence: bool = True) -> dict:
    """Run (or continue) a training run in `run_dir`; returns the final evaluation per seed.

    One program trains a member per key (`seed_keys(config)` unless given); with `hypers`
    (`Hyperparams` batched like `keys`) each member trains with its own numeric knobs
    (`jaxplan.sweep`). Metrics, checkpoints and `eval.json` index members as seeds. The envs are
    split over `mesh` (every device JAX sees when None; `jaxplan.training.distributed`); `trainer`, when
    given, must be split over it. With several processes, all run this and process 0 writes.
    `log` names extra metric writers (`jaxplan.training.loggers`: "tensorboard", "wandb"). After every chunk
    the losses and parameters are checked: non-finite ones raise `Diverged` before that chunk is
    checkpointed (its metrics rows are kept, with NaN losses), unless `stop_on_divergence` is False
    (a sweep, where a diverging setting is a result).
    """
    mesh = distributed.make_mesh() if mesh is None else mesh
    trainer = distributed.sharded_trainer(config, mesh) if trainer is None else trainer
    if trainer.shards.count != mesh.size or (mesh.size > 1) != (trainer.shards.axis is not None):
        raise ValueError(f"the trainer is split in {trainer.shards.count} block(s) but the mesh has {mesh.size} "
                         "device(s): make it with jaxplan.training.distributed.sharded_trainer")
    writer = jax.process_index() == 0
    # Plain NumPy inputs: every process passes the same values, which jit takes as replicated.
    keys = np.asarray(jax.random.key_data(seed_keys(config) if keys is None else keys))
    hypers = None if hypers is None else jax.tree.map(np.asarray, hypers)
    seeds = keys.shape[0]
    state = distributed.sharded_init(trainer, mesh, keys, hypers)
    if config.init_params and not resume:
        state = start_from(trainer, state, config.init_params)
    run = distributed.sharded_run(trainer, mesh, state, config.chunk_iterations, hypers is not None)
    ckpt_dir = os.path.join(run_dir, "checkpoints")
    iteration, rows, wall_before = 0, [], 0.0
    if resume:
        _, state, meta = checkpoint.restore_latest(ckpt_dir, state)
        iteration, wall_before = int(meta["iteration"]), float(meta["wall_s"])
        rows = [r for r in read_metrics(run_dir) if r["env_steps"] <= iteration * config.num_envs]
        print(f"resuming {run_dir} at env step {iteration * config.num_envs}", file=sys.stderr)
    origin = provenance.provenance()  # the code that trains, not whatever the checkout holds when it ends
    progress = Progress(config.total_env_steps, seeds)
    writers = loggers.make_writers(log, run_dir, dataclasses.asdict(config)) if writer else []
    if writer and iteration < config.iterations:
        print(f"compiling the training program; progress every {config.log_every:,} env steps, a checkpoint every "
              f"{config.checkpoint_every:,}", file=sys.stderr)
    started = time.perf_counter()
    if writer:
        progress.wait_for_first_chunk(iteration * config.num_envs)
    try:
        while iteration < config.iterations:
            chunk_start = time.perf_counter()
            state, metrics = run(state, np.int32(iteration), hypers)
            metrics = distributed.to_host(metrics)
            iteration += config.chunk_iterations
            env_steps = iteration * config.num_envs
            seconds = time.perf_counter() - chunk_start
            wall = wall_before + time.perf_counter() - started
            new_rows = chunk_rows(metrics, env_steps, wall, config.log_every * seeds / seconds,
                                  distributed.to_host(state.updates))
            rows.extend(new_rows)
            if stop_on_divergence:
                try:
                    _check_finite(state, new_rows, env_steps, ckpt_dir)
                except Diverged:
                    if writer:
                        write_metrics(run_dir, rows)
                        progress.close()
                    raise
            if writer:
                write_metrics(run_dir, rows)
                for metric_writer in writers:
                    metric_writer.write(new_rows)
                progress.update(env_steps, {k: mean_over_seeds(new_rows, k) for k in new_rows[0]})
            if env_steps % config.checkpoint_every == 0 or iteration >= config.iterations:
                checkpoint.save(ckpt_dir, env_steps, state, {"iteration": iteration, "wall_s": wall})
                if writer:
                    meta = {"env_steps": env_steps, "wall_s": wall, "num_seeds": seeds}
                    for folder, params in params_folders(state).items():
                        checkpoint.save_params(os.path.join(run_dir, folder), env_steps, distributed.to_host(params),
                                               meta, keep=config.keep_params)
    finally:
        progress.stop()  # the first chunk's heartbeat ends with the loop, however it ends
    if writer:
        progress.close()
        for metric_writer in writers:
            metric_writer.close()
    results: dict[str, Any] = {"split": "validation", "seed": splits.VALIDATION_SEED,
                               "train_wall_s": round(wall_before + time.perf_counter() - started, 1),
                               "provenance": origin}
    # Every process evaluates the same replicated parameters on its own devices; process 0 writes.
    results.update(evaluate_policy(trainer, distributed.to_host(state.policy_params), config.eval_episodes))
    if writer:
        with open(os.path.join(run_dir, "eval.json"), "w") as f:
            json.dump(results, f, indent=2)
    return results

