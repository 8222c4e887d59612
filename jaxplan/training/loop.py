"""The training loop: a run's compiled scan in chunks, with progress, metrics, checkpoints and its end-of-run check.

The compiled scan runs in chunks of `log_every` env steps; between chunks the host
prints progress, appends metrics and writes checkpoints. Nothing impure runs inside.
`python -m jaxplan.train` (`jaxplan.cli.train`) is its command line.
"""

from __future__ import annotations

import dataclasses
import json
import os
import signal
import sys
import time
from typing import Any

import jax
import jax.numpy as jnp
import numpy as np
from jax.sharding import Mesh

from jaxplan import provenance
from jaxplan.agents import Trainer, seed_keys
from jaxplan.agents.common import Hyperparams, components_of
from jaxplan.agents.config import TrainConfig
from jaxplan.evaluation import splits
from jaxplan.training import checkpoint, distributed, loggers, memory, program_cache, stopping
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


def _wait(tree: Any) -> None:
    """Until every array of `tree` is computed, sleeping in small steps: the main thread stays in Python, so a
    signal's handler runs at once rather than when the chunk ends."""
    leaves = [leaf for leaf in jax.tree.leaves(tree) if isinstance(leaf, jax.Array)]
    while not all(leaf.is_ready() for leaf in leaves):
        time.sleep(0.005)


def save_step(run_dir: str, env_steps: int, state: Any, meta: dict, keep_params: int, seeds: int) -> None:
    """Checkpoint step `env_steps` as one unit (`jaxplan.training.checkpoint`): the TrainState, then the params
    files (process 0), then the step's record. A crash before the record leaves a step `checkpoint.tidy` removes."""
    ckpt_dir = os.path.join(run_dir, "checkpoints")
    checkpoint.save_state(ckpt_dir, env_steps, state, meta)
    files = ()
    if jax.process_index() == 0:
        files = _save_params_files(run_dir, env_steps, state, meta["wall_s"], keep_params, seeds)
        checkpoint.crash_point("params_saved")
    checkpoint.commit(ckpt_dir, env_steps, files)


def _save_params_files(run_dir: str, step: int, state: Any, wall_s: float, keep_params: int, seeds: int
                       ) -> tuple[str, ...]:
    """Part 2 of step `step`: a params file per folder the run saves; their paths, relative to `run_dir`."""
    meta = {"env_steps": step, "wall_s": wall_s, "num_seeds": seeds}
    return tuple(os.path.relpath(checkpoint.save_params(os.path.join(run_dir, folder), step,
                                                        distributed.to_host(params), meta, keep=keep_params), run_dir)
                 for folder, params in params_folders(state).items())


def _params_intact(run_dir: str, step: int, state: Any) -> bool:
    """Step `step`'s record lists a params file of each folder the run saves, and each is there and intact."""
    ckpt_dir = os.path.join(run_dir, "checkpoints")
    listed = checkpoint.read_record(ckpt_dir, step)["files"]
    wanted = {os.path.join(folder, f"{step}.msgpack") for folder in params_folders(state)}
    return wanted <= set(listed) and checkpoint.files_intact(ckpt_dir, step)


def _restore(run_dir: str, state: Any, config: TrainConfig, seeds: int) -> tuple[Any, int, float]:
    """A resumed run's (state, iteration, wall seconds): its folder tidied (incomplete steps removed), the newest
    intact step restored (corrupt newer ones set aside in `<run_dir>/set_aside`), and that step's params files
    written again from its state when they are missing or damaged. A folder without a complete step starts over."""
    ckpt_dir = os.path.join(run_dir, "checkpoints")
    writer = jax.process_index() == 0
    if writer:
        for line in checkpoint.tidy(ckpt_dir):
            print(f"{run_dir}: removed the incomplete {line}", file=sys.stderr)
    if checkpoint.latest_step(ckpt_dir) is None:
        print(f"{run_dir} has no complete checkpoint: training it from the start", file=sys.stderr)
        return state, 0, 0.0
    step, state, meta = checkpoint.restore_latest(ckpt_dir, state,
                                                  aside=os.path.join(run_dir, "set_aside") if writer else None)
    if writer and not _params_intact(run_dir, step, state):
        print(f"{run_dir}: the params files of step {step} were missing or damaged; written again from its "
              "checkpoint", file=sys.stderr)
        checkpoint.commit(ckpt_dir, step,
                          _save_params_files(run_dir, step, state, meta["wall_s"], config.keep_params, seeds))
    print(f"resuming {run_dir} at env step {step}", file=sys.stderr)
    return state, int(meta["iteration"]), float(meta["wall_s"])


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
    (a sweep, where a diverging setting is a result). SIGTERM or SIGINT stops the run after its chunk with a
    checkpoint (`jaxplan.training.stopping.Stopped`); a write the disk refuses raises
    `checkpoint.WriteFailed`, the last complete checkpoint intact.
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
    ckpt_dir = os.path.join(run_dir, "checkpoints")
    progress = Progress(config.total_env_steps, seeds)
    if writer:
        print(f"compiling the training program; progress every {config.log_every:,} env steps, a checkpoint every "
              f"{config.checkpoint_every:,}", file=sys.stderr)
        progress.wait_for_first_chunk(0)
    started = time.perf_counter()  # the wall time counts the compile, as the first chunk's did before
    try:
        # Compiled for the state's shapes before the state exists: its memory analysis (every buffer the chunk
        # allocates) is checked first, and the chunks run this very program.
        abstract = distributed.abstract_init(trainer, mesh, keys, hypers)
        run = distributed.sharded_run(trainer, mesh, abstract, config.chunk_iterations, hypers is not None)
        run = program_cache.compile(run.lower(abstract, np.int32(0), hypers))
        memory.check_program(run, config, mesh)
        state = distributed.sharded_init(trainer, mesh, keys, hypers)
        iteration, rows, wall_before = 0, [], 0.0
        if resume:
            state, iteration, wall_before = _restore(run_dir, state, config, seeds)
            rows = [r for r in read_metrics(run_dir) if r["env_steps"] <= iteration * config.num_envs]
            progress.done = iteration * config.num_envs
        if config.init_params and iteration == 0:
            state = start_from(trainer, state, config.init_params)
    except BaseException:
        progress.stop()
        raise
    origin = provenance.provenance()  # the code that trains, not whatever the checkout holds when it ends
    writers = loggers.make_writers(log, run_dir, dataclasses.asdict(config)) if writer else []
    try:
        with stopping.StopRequests() as requests:
            while iteration < config.iterations:
                chunk_start = time.perf_counter()
                state, metrics = run(state, np.int32(iteration), hypers)
                _wait(metrics)
                metrics = distributed.to_host(metrics)
                iteration += config.chunk_iterations
                env_steps = iteration * config.num_envs
                seconds = time.perf_counter() - chunk_start
                wall = wall_before + time.perf_counter() - started
                new_rows = chunk_rows(metrics, env_steps, wall, config.log_every * seeds / seconds,
                                      distributed.to_host(state.updates), components_of(trainer.env))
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
                stop = distributed.any_process(requests.signum is not None)
                if env_steps % config.checkpoint_every == 0 or iteration >= config.iterations or stop:
                    save_step(run_dir, env_steps, state, {"iteration": iteration, "wall_s": wall},
                              config.keep_params, seeds)
                if stop:
                    if writer:
                        progress.close()
                    signum = requests.signum or signal.SIGTERM  # another process's signal stops this one too
                    command = "sweep" if os.path.isfile(os.path.join(run_dir, "sweep.json")) else "train"
                    raise stopping.Stopped(f"stopped by {signal.Signals(signum).name} at env step {env_steps:,} of "
                                           f"{config.total_env_steps:,}; checkpoint {ckpt_dir}/{env_steps}; continue "
                                           f"with: jaxplan {command} --resume {run_dir}", signum)
    except checkpoint.WriteFailed:
        if writer:
            progress.close()
            try:  # the step the disk refused, gone: the space back, the last complete step intact
                checkpoint.tidy(ckpt_dir)
            except OSError:
                pass  # the next --resume tidies it
        raise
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
        checkpoint.write_atomic(os.path.join(run_dir, "eval.json"), json.dumps(results, indent=2).encode())
    return results
