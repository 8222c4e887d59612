"""`python -m jaxplan.train`: train a DQN or PQN planner, with progress, metrics, checkpoints and evaluation.

The compiled scan runs in chunks of `log_every` env steps; between chunks the host
prints progress, appends metrics and writes checkpoints. Nothing impure runs inside.
"""

from __future__ import annotations

import argparse
import csv
import dataclasses
import functools
import json
import os
import shutil
import sys
import time
from typing import Any

import jax
import jax.numpy as jnp
import numpy as np
from jax.sharding import Mesh

from jaxplan import checkpoint, distributed, loggers, provenance
from jaxplan.agents import Trainer, seed_keys
from jaxplan.agents.common import Hyperparams
from jaxplan.cli import OneLineParser
from jaxplan.config import PRESETS, TrainConfig, config_from_dict, json_tuples, read_config
from jaxplan.evaluation import rollouts, splits
from jaxplan.world.environment import Environment
from jaxplan.world.registry import evaluation_suite, make, registered

METRIC_FIELDS = ("env_steps", "seed", "wall_s", "steps_per_s", "epsilon", "loss", "mean_q", "episodes",
                 "episode_return", "episode_length", "success_rate", "collision_rate", "timeout_rate", "updates",
                 "teacher_agreement")


def _env_param(text: str) -> tuple[str, Any]:
    """NAME=VALUE of --env-param: a number, true/false, or comma-separated numbers for a tuple field."""
    name, sep, value = text.partition("=")
    try:
        parts = [json.loads(v) for v in value.split(",")]
    except json.JSONDecodeError:
        parts = []
    if not sep or not name.isidentifier() or not parts or not all(isinstance(v, int | float) for v in parts):
        raise argparse.ArgumentTypeError(f"--env-param takes NAME=NUMBER or NAME=N1,N2, got {text!r}")
    return name, tuple(parts) if len(parts) > 1 else parts[0]


def read_config_file(path: str) -> dict:
    """A --config file's fields: JSON (a run's config.json) or YAML."""
    try:
        with open(path) as f:
            text = f.read()
        if path.endswith((".yaml", ".yml")):
            import yaml

            try:
                values = yaml.safe_load(text)
            except yaml.YAMLError as error:
                raise ValueError(str(error).replace("\n", " ")) from error
        else:
            values = json.loads(text)
    except (OSError, ValueError) as error:  # JSON's parse errors are ValueErrors
        raise ValueError(f"--config {path}: {getattr(error, 'strerror', None) or error}") from error
    if not isinstance(values, dict):
        raise ValueError(f"--config {path}: expected a mapping of TrainConfig fields, got {type(values).__name__}")
    return values


def build_parser() -> argparse.ArgumentParser:
    parser = OneLineParser(prog="python -m jaxplan.train", description=__doc__.splitlines()[0],
                     formatter_class=argparse.ArgumentDefaultsHelpFormatter)
    parser.add_argument("--preset", choices=sorted(PRESETS), default="default",
                        help="starting values; flags given explicitly override them")
    parser.add_argument("--resume", metavar="RUN_DIR", default=None,
                        help="continue the run in RUN_DIR from its latest checkpoint (its config is reused)")
    parser.add_argument("--overwrite", action="store_true",
                        help="replace the run already in --run-dir (refused without it: a folder holds one run)")
    parser.add_argument("--log", metavar="WRITERS", default="",
                        help="extra metric writers beside metrics.jsonl/csv: tensorboard, wandb (comma-separated; "
                             "W&B runs offline unless WANDB_MODE is set)")
    where = parser.add_argument_group("devices and hosts (jaxplan.distributed); none of these is in the config")
    where.add_argument("--devices", type=int, default=None,
                       help="devices to split the envs over (default: every device JAX sees, on every host)")
    where.add_argument("--coordinator", metavar="HOST:PORT", default=None,
                       help="process 0's address, to join several processes into one run")
    where.add_argument("--num-processes", type=int, default=None, help="processes in the run (with --coordinator)")
    where.add_argument("--process-id", type=int, default=None, help="this process's index (with --coordinator)")
    parser.add_argument("--config", metavar="FILE", default=None,
                        help="TrainConfig fields from a JSON file (a run's config.json) or YAML; flags override it")
    parser.add_argument("--env-param", metavar="NAME=VALUE", type=_env_param, action="append", default=None,
                        help="set an EnvParams field of the env (repeatable), e.g. --env-param num_obstacles=3; "
                             "see help(jaxplan.EnvParams)")
    for field in dataclasses.fields(TrainConfig):
        if field.name == "env_overrides":
            continue  # --env-param
        flag = "--" + field.name.replace("_", "-")
        help_text = field.metadata["help"]
        if field.name == "env":
            help_text = f"one of {', '.join(registered())}, or gymnax:<id> for a gymnax env"
        if isinstance(field.default, bool):
            parser.add_argument(flag, action=argparse.BooleanOptionalAction, default=argparse.SUPPRESS,
                                help=f"{help_text} (default: {field.default})")
        elif isinstance(field.default, tuple):
            parser.add_argument(flag, type=lambda text: tuple(int(v) for v in text.split(",")),
                                default=argparse.SUPPRESS, metavar="A,B,C",
                                help=f"{help_text} (default: {','.join(map(str, field.default))})")
        else:
            parser.add_argument(flag, type=type(field.default), default=argparse.SUPPRESS,
                                help=f"{help_text} (default: {field.default!r})")
    return parser


def config_from_args(args: argparse.Namespace) -> TrainConfig:
    """The preset's values, overridden by the --config file's, overridden by the flags that were given."""
    given = {f.name: getattr(args, f.name) for f in dataclasses.fields(TrainConfig) if hasattr(args, f.name)}
    # A run's config.json names its folder: a new run from it gets a new folder unless --run-dir says otherwise.
    from_file = {k: v for k, v in read_config_file(args.config).items() if k != "run_dir"} if args.config else {}
    values = {**PRESETS[args.preset], **from_file, **given}
    if args.env_param:
        values["env_overrides"] = (*json_tuples(values.get("env_overrides", ())), *args.env_param)
    return config_from_dict(values, source=args.config or "flags")


class Progress:
    """A one-line progress bar on stderr (a line per update when stderr is not a terminal)."""

    def __init__(self, total: int, seeds: int = 1):
        self.total, self.seeds = total, seeds
        self.tty = sys.stderr.isatty()

    def update(self, steps: int, row: dict) -> None:
        """`steps` of each seed; `row["steps_per_s"]` is the last chunk's rate over all seeds, which excludes
        the first chunk's compile."""
        fraction = steps / self.total
        rate = row["steps_per_s"]
        eta = (self.total - steps) * self.seeds / max(rate, 1e-9)
        bar = "#" * int(24 * fraction) + "." * (24 - int(24 * fraction))
        # Before the first update (the replay still filling) the metrics hold no loss and no Q: say so instead.
        learning = row["loss"] is not None
        loss = f"loss {row['loss']:.4f} | Q {row['mean_q']:.2f}" if learning else "filling replay, no update yet"
        if row.get("teacher_agreement") is not None:
            loss += f" | teacher {row['teacher_agreement']:.2f}"
        episodes = ("no episode ended yet" if row["episode_return"] is None else
                    f"return {row['episode_return']:.2f} | success {row['success_rate']:.2f}")
        text = (f"[{bar}] {100 * fraction:5.1f}% {steps}/{self.total} | {rate:6.0f} env steps/s | "
                f"eps {row['epsilon']:.3f} | {loss} | {episodes} | ETA {eta / 60:.1f} min")
        sys.stderr.write(("\r" + text) if self.tty else (text + "\n"))
        sys.stderr.flush()

    def close(self) -> None:
        if self.tty:
            sys.stderr.write("\n")


def chunk_rows(metrics: dict, env_steps: int, wall_s: float, steps_per_s: float, updates: np.ndarray) -> list[dict]:
    """One metrics row per seed from a chunk's stacked per-iteration metrics (seed, iteration)."""
    rows = []
    for seed in range(metrics["episodes"].shape[0]):
        m = {k: v[seed] for k, v in metrics.items()}
        episodes = int(m["episodes"].sum())
        per_episode = functools.partial(_per_episode, m, episodes)
        updated = m["updated"]
        rows.append({
            "env_steps": env_steps, "seed": seed, "wall_s": round(wall_s, 2), "steps_per_s": round(steps_per_s, 1),
            "epsilon": float(m["epsilon"][-1]),
            # None (JSON null, an empty CSV cell) where no update ran: NaN is kept for what diverged.
            "loss": float(m["loss"][updated].mean()) if updated.any() else None,
            "mean_q": float(m["mean_q"][updated].mean()) if updated.any() else None,
            "episodes": episodes, "episode_return": per_episode("return_sum"),
            "episode_length": per_episode("length_sum"), "success_rate": per_episode("successes"),
            "collision_rate": per_episode("collisions"), "timeout_rate": per_episode("timeouts"),
            "updates": int(updates[seed]),
            # The share of a minibatch's greedy actions that are the teacher's (PQN with a teacher only).
            "teacher_agreement": (float(m["teacher_agreement"][updated].mean())
                                  if "teacher_agreement" in m and updated.any() else None),
        })
    return rows


def _per_episode(metrics: dict, episodes: int, name: str) -> float | None:
    return float(metrics[name].sum() / episodes) if episodes else None


def _mean_over_seeds(rows: list[dict], name: str) -> float | None:
    values = [r[name] for r in rows if r[name] is not None]
    return float(np.mean(values)) if values else None


def _write_metrics(run_dir: str, rows: list[dict]) -> None:
    """metrics.jsonl (the record) and metrics.csv (for spreadsheets), rewritten whole, atomically."""
    for name, write in (("metrics.jsonl", lambda f: f.writelines(json.dumps(r) + "\n" for r in rows)),
                        ("metrics.csv", lambda f: _csv(f, rows))):
        path = os.path.join(run_dir, name)
        with open(path + ".tmp", "w") as f:
            write(f)
        os.replace(path + ".tmp", path)


def _csv(f, rows: list[dict]) -> None:
    writer = csv.DictWriter(f, fieldnames=METRIC_FIELDS)
    writer.writeheader()
    writer.writerows(rows)


def _read_metrics(run_dir: str) -> list[dict]:
    path = os.path.join(run_dir, "metrics.jsonl")
    if not os.path.exists(path):
        return []
    rows = []
    with open(path) as f:
        for number, line in enumerate(f, 1):
            if line.strip():
                try:
                    rows.append(json.loads(line))
                except json.JSONDecodeError as error:
                    raise ValueError(f"{path} line {number} is not a metrics row ({error})") from error
    return rows


def evaluation_scenarios(trainer: Trainer) -> dict[str, tuple[Any, Any]]:
    """What the end-of-run check evaluates, by name: the env trained on, or every suite scenario
    (with its registered params and the run's env_overrides, its sensing noise among them) for the mixture."""
    if trainer.config.env == "mixture":
        return {name: make(name, **dict(trainer.config.env_overrides)) for name in evaluation_suite()}
    return {trainer.config.env: (trainer.env, trainer.env_params)}


def greedy_rollout(trainer: Trainer, env: Any, env_params: Any, episodes: int):
    """Jitted `(params of one seed, key) -> EpisodeStats` of the trainer's greedy policy on `episodes` episodes."""
    return jax.jit(lambda p, key: rollouts.rollout(env, env_params, rollouts.greedy_q_policy(trainer.network, p),
                                                   key, episodes))


def evaluate_policy(trainer: Trainer, params: Any, episodes: int) -> dict:
    """Greedy rates with intervals and the comparison's means on validation episodes, per seed
    (`params` stacked over seeds) and scenario: {"seed_0": {scenario: summary}, ...}.

    The validation split (`jaxplan.evaluation.splits`): what a run is judged by while it is designed.
    Final figures come from `python -m jaxplan.evaluate --split test`.
    """
    seeds = jax.tree.leaves(params)[0].shape[0]
    results: dict[str, dict] = {f"seed_{seed}": {} for seed in range(seeds)}
    if episodes == 0:
        return results
    if not isinstance(trainer.env, Environment):  # not the ball world: greedy returns, no success flags
        return _evaluate_returns(trainer, params, episodes, results)
    for scenario, (env, env_params) in evaluation_scenarios(trainer).items():
        rollout = greedy_rollout(trainer, env, env_params, episodes)
        for seed in range(seeds):
            stats = rollout(jax.tree.map(lambda x, s=seed: x[s], params), splits.scenario_key("validation", scenario))
            results[f"seed_{seed}"][scenario] = rollouts.summarise(stats, dt=float(env_params.dt))
    return results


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


def _evaluate_returns(trainer: Trainer, params: Any, episodes: int, results: dict) -> dict:
    env, env_params, name = trainer.env, trainer.env_params, trainer.config.env
    max_steps = int(getattr(env_params, "max_steps_in_episode", 0) or getattr(env_params, "max_steps", 0) or 10_000)
    rollout = jax.jit(lambda p, key: rollouts.episode_returns(
        env, env_params, lambda obs: jax.numpy.argmax(trainer.network.apply(p, obs), -1), key, episodes, max_steps))
    for seed in range(len(results)):
        seed_params = jax.tree.map(lambda x, s=seed: x[s], params)
        returns, lengths = rollout(seed_params, splits.scenario_key("validation", name))
        results[f"seed_{seed}"][name] = rollouts.summarise_returns(returns, lengths)
    return results


def initial_params(trainer: Trainer, run_dir: str, members: int) -> Any:
    """`run_dir`'s latest parameters, every member stacked, checked against `members` members of `trainer`'s
    network (TrainConfig.init_params); ValueError naming the field otherwise."""
    from jaxplan import policy

    run = policy.load(run_dir, policy.ENSEMBLE)
    if run.members != members:
        raise ValueError(f"init_params: {run_dir} has {run.members} member(s), this run trains {members}")
    like = jax.eval_shape(trainer.network.init, jax.random.key(0), policy._example_obs(trainer))
    if (jax.tree.structure(like) != jax.tree.structure(run.params)
            or any(a.shape != b.shape[1:] for a, b in zip(jax.tree.leaves(like), jax.tree.leaves(run.params)))):
        raise ValueError(f"init_params: {run_dir}'s network differs from this run's (torso, head or image); "
                         "a fine-tune needs the same one")
    return run.params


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


def train(config: TrainConfig, run_dir: str, resume: bool = False, trainer: Trainer | None = None,
          keys: jax.Array | None = None, hypers: Hyperparams | None = None, mesh: Mesh | None = None,
          log: tuple[str, ...] = (), stop_on_divergence: bool = True) -> dict:
    """Run (or continue) a training run in `run_dir`; returns the final evaluation per seed.

    One program trains a member per key (`seed_keys(config)` unless given); with `hypers`
    (`Hyperparams` batched like `keys`) each member trains with its own numeric knobs
    (`jaxplan.sweep`). Metrics, checkpoints and `eval.json` index members as seeds. The envs are
    split over `mesh` (every device JAX sees when None; `jaxplan.distributed`); `trainer`, when
    given, must be split over it. With several processes, all run this and process 0 writes.
    `log` names extra metric writers (`jaxplan.loggers`: "tensorboard", "wandb"). After every chunk
    the losses and parameters are checked: non-finite ones raise `Diverged` before that chunk is
    checkpointed (its metrics rows are kept, with NaN losses), unless `stop_on_divergence` is False
    (a sweep, where a diverging setting is a result).
    """
    mesh = distributed.make_mesh() if mesh is None else mesh
    trainer = distributed.sharded_trainer(config, mesh) if trainer is None else trainer
    if trainer.shards.count != mesh.size or (mesh.size > 1) != (trainer.shards.axis is not None):
        raise ValueError(f"the trainer is split in {trainer.shards.count} block(s) but the mesh has {mesh.size} "
                         "device(s): make it with jaxplan.distributed.sharded_trainer")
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
        rows = [r for r in _read_metrics(run_dir) if r["env_steps"] <= iteration * config.num_envs]
        print(f"resuming {run_dir} at env step {iteration * config.num_envs}", file=sys.stderr)
    origin = provenance.provenance()  # the code that trains, not whatever the checkout holds when it ends
    progress = Progress(config.total_env_steps, seeds)
    writers = loggers.make_writers(log, run_dir, dataclasses.asdict(config)) if writer else []
    started = time.perf_counter()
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
                    _write_metrics(run_dir, rows)
                    progress.close()
                raise
        if writer:
            _write_metrics(run_dir, rows)
            for metric_writer in writers:
                metric_writer.write(new_rows)
            progress.update(env_steps, {k: _mean_over_seeds(new_rows, k) for k in new_rows[0]})
        if env_steps % config.checkpoint_every == 0 or iteration >= config.iterations:
            checkpoint.save(ckpt_dir, env_steps, state, {"iteration": iteration, "wall_s": wall})
            if writer:
                meta = {"env_steps": env_steps, "wall_s": wall, "num_seeds": seeds}
                for folder, params in params_folders(state).items():
                    checkpoint.save_params(os.path.join(run_dir, folder), env_steps, distributed.to_host(params),
                                           meta, keep=config.keep_params)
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


def default_run_dir(config: TrainConfig, root: str = "runs") -> str:
    """`config.run_dir`, or `<root>/<env>-<time>` when it is empty."""
    return config.run_dir or os.path.join(root, f"{config.env}-{time.strftime('%Y%m%d-%H%M%S')}")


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


def check_new_run_dir(run_dir: str, overwrite: bool) -> None:
    """ValueError unless `run_dir` is new or empty: a second run into a run's folder would mix the two. With
    `overwrite`, a previous run's folder (it has a config.json) is removed first; any other folder is refused."""
    if os.path.exists(run_dir) and not os.path.isdir(run_dir):
        raise ValueError(f"--run-dir {run_dir} is a file, not a folder")
    if not os.path.isdir(run_dir) or not os.listdir(run_dir):
        return
    if not overwrite:
        raise ValueError(f"--run-dir {run_dir} is not empty: continue it with --resume {run_dir}, or replace it "
                         "with --overwrite")
    if not os.path.isfile(os.path.join(run_dir, "config.json")):
        raise ValueError(f"--overwrite: {run_dir} holds no run (no config.json); refusing to delete it")
    shutil.rmtree(run_dir)


def check_resume_flags(args: argparse.Namespace, saved: TrainConfig) -> None:
    """ValueError naming every flag given with --resume that would change the run's saved config: a resumed run
    keeps the config it started with (devices, processes and --log may change)."""
    if args.preset != "default" or args.config or args.env_param:
        raise ValueError("--resume continues the run's saved config: --preset, --config and --env-param cannot "
                         "change it")
    given = {f.name: getattr(args, f.name) for f in dataclasses.fields(TrainConfig) if hasattr(args, f.name)}
    differ = [f"--{name.replace('_', '-')} {value!r} (the run has {getattr(saved, name)!r})"
              for name, value in given.items() if value != getattr(saved, name)]
    if differ:
        raise ValueError(f"--resume continues the run's saved config; these flags differ from it: {', '.join(differ)}")


def write_config(run_dir: str, config: TrainConfig) -> None:
    """Make a new run folder and record the config it starts with (what `--resume` reads)."""
    os.makedirs(run_dir, exist_ok=True)
    with open(os.path.join(run_dir, "config.json"), "w") as f:
        json.dump(dataclasses.asdict(config), f, indent=2)


def join_devices(args: argparse.Namespace) -> Mesh:
    """Join a multi-process run when asked (one line of error for bad flags), then the mesh of --devices."""
    several = (args.coordinator, args.num_processes, args.process_id)
    if any(v is not None for v in several):
        if any(v is None for v in several):
            raise ValueError("--coordinator, --num-processes and --process-id go together")
        if not 0 <= args.process_id < args.num_processes:
            raise ValueError(f"--process-id must be in [0, {args.num_processes - 1}], got {args.process_id}")
        distributed.initialize(args.coordinator, args.num_processes, args.process_id)
    elif os.environ.get("JAX_COORDINATOR_ADDRESS") or os.environ.get("SLURM_NTASKS", "1") != "1":
        distributed.initialize(None, None, None)  # the cluster's own settings
    return distributed.make_mesh(args.devices)


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    try:  # everything that can reject the user's input; failures later are bugs and keep their traceback
        if args.resume:
            if not os.path.isfile(os.path.join(args.resume, "config.json")):
                raise ValueError(f"--resume: {args.resume} is not a run folder (no config.json)")
            config, run_dir = read_config(args.resume), args.resume
            check_resume_flags(args, config)
            if checkpoint.latest_step(os.path.join(run_dir, "checkpoints")) is None:
                raise ValueError(f"--resume: no checkpoint in {run_dir}/checkpoints")
        else:
            config = config_from_args(args)
            run_dir = default_run_dir(config)
            if jax.process_index() == 0:
                check_new_run_dir(run_dir, args.overwrite)
        log = loggers.parse_kinds(args.log)
        mesh = join_devices(args)
        trainer = distributed.sharded_trainer(config, mesh)
        check_memory(trainer, config, mesh)
        if config.init_params and not args.resume:
            initial_params(trainer, config.init_params, config.num_seeds)
        if not args.resume and jax.process_index() == 0:
            write_config(run_dir, config)
    except (ValueError, OSError) as error:
        sys.stderr.write(f"error: {error}\n")
        return 2
    if jax.process_index() == 0:
        print(f"run folder: {run_dir} ({mesh.size} device(s), {jax.process_count()} process(es))", file=sys.stderr)
    try:
        results = train(config, run_dir, resume=bool(args.resume), trainer=trainer, mesh=mesh, log=log)
    except Diverged as error:
        sys.stderr.write(f"error: {error}\n")
        return 3
    except (ValueError, OSError) as error:
        if not args.resume:  # a fresh run's input was checked above: anything else is a bug, with its traceback
            raise
        # What a resumed run reads (checkpoints, metrics.jsonl) can be damaged: say which, in one line.
        sys.stderr.write(f"error: --resume {run_dir}: {str(error).splitlines()[0]}\n")
        return 2
    if jax.process_index() != 0:
        return 0
    for seed in range(config.num_seeds):
        for scenario, summary in results[f"seed_{seed}"].items():
            if "success_rate" not in summary:
                print(f"seed index {seed} (root seed {config.seed}): greedy on {summary['episodes']} validation "
                      f"{scenario} episodes: mean return {summary['mean_return']:.2f} (95% interval "
                      f"{summary['return_ci95'][0]:.2f} to {summary['return_ci95'][1]:.2f}), mean length "
                      f"{summary['mean_length']:.1f}")
                continue
            print(f"seed index {seed} (root seed {config.seed}): greedy on {summary['episodes']} validation "
                  f"{scenario} episodes: success {summary['success_rate']:.3f}, collision "
                  f"{summary['collision_rate']:.3f}, timeout {summary['timeout_rate']:.3f}, mean deviation "
                  f"{summary['deviation_mean_m']:.3f} m")
    print(f"trained in {results['train_wall_s']} s; results in {run_dir}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
