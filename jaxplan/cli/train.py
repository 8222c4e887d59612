"""`jaxplan train` (`python -m jaxplan.train`): train a DQN or PQN planner, with progress, metrics and checkpoints."""

from __future__ import annotations

import argparse
import dataclasses
import json
import os
import sys
from typing import Any

import jax
from jax.sharding import Mesh

from jaxplan.agents.config import TrainConfig, config_from_dict, json_tuples, read_config
from jaxplan.agents.presets import DESCRIPTIONS, PRESETS
from jaxplan.cli.common import ENDED_EARLY, OneLineParser, ended_early, fail, read_config_file, releasing
from jaxplan.training import distributed, loggers
from jaxplan.training.fine_tune import initial_params
from jaxplan.training.loop import Diverged, train
from jaxplan.training.memory import TooLarge, check_memory
from jaxplan.training.run_folder import check_new_run_dir, default_run_dir, forget_new_run, hold, write_config
from jaxplan.world.registry import registered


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


def build_parser() -> argparse.ArgumentParser:
    parser = OneLineParser(prog="jaxplan train", description=__doc__.splitlines()[0],
                     formatter_class=argparse.ArgumentDefaultsHelpFormatter)
    parser.add_argument("--preset", choices=sorted(PRESETS), default="default", metavar="NAME",
                        help="starting values, flags given explicitly override them: "
                             + "; ".join(f"{name}: {text}" for name, text in DESCRIPTIONS.items()))
    parser.add_argument("--resume", metavar="RUN_DIR", default=None,
                        help="continue the run in RUN_DIR from its latest checkpoint (its config is reused)")
    parser.add_argument("--overwrite", action="store_true",
                        help="replace the run already in --run-dir (refused without it: a folder holds one run)")
    parser.add_argument("--log", metavar="WRITERS", default="",
                        help="extra metric writers beside metrics.jsonl/csv: tensorboard, wandb (comma-separated; "
                             "W&B runs offline unless WANDB_MODE is set)")
    where = parser.add_argument_group("devices and hosts (jaxplan.training.distributed); none of these is in the "
                                      "config")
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
    return releasing(_run, build_parser().parse_args(argv))  # the run folder's lock goes however the run ends


def _run(args: argparse.Namespace, held: list) -> int:
    try:  # everything that can reject the user's input; failures later are bugs and keep their traceback
        if args.resume:
            if not os.path.isfile(os.path.join(args.resume, "config.json")):
                raise ValueError(f"--resume: {args.resume} is not a run folder (no config.json)")
            config, run_dir = read_config(args.resume), args.resume
            check_resume_flags(args, config)
        else:
            config = config_from_args(args)
            run_dir = default_run_dir(config)
            check_new_run_dir(run_dir, args.overwrite, remove=False)  # nothing deleted before the folder is held
        log = loggers.parse_kinds(args.log)
        mesh = join_devices(args)
        if jax.process_index() == 0:  # one writer per run folder: process 0 holds it until this process ends
            held.append(hold(run_dir))
            if not args.resume:
                check_new_run_dir(run_dir, args.overwrite)
        trainer = distributed.sharded_trainer(config, mesh)
        check_memory(trainer, config, mesh)
        if config.init_params and not args.resume:
            initial_params(trainer, config.init_params, config.num_seeds)
        if not args.resume and jax.process_index() == 0:
            write_config(run_dir, config)
    except (ValueError, OSError) as error:
        return fail(error)
    if jax.process_index() == 0:
        print(f"run folder: {run_dir} ({mesh.size} device(s), {jax.process_count()} process(es))", file=sys.stderr)
    try:
        results = train(config, run_dir, resume=bool(args.resume), trainer=trainer, mesh=mesh, log=log)
    except Diverged as error:
        sys.stderr.write(f"error: {error}\n")
        return 3
    except ENDED_EARLY as error:
        return ended_early(error, run_dir)
    except TooLarge as error:  # the compiled chunk's own memory analysis, before the state is allocated
        if not args.resume and jax.process_index() == 0:
            forget_new_run(run_dir)
        return fail(error)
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
    if config.env in registered():  # the ball world: the next step is the comparison
        member = " --seed-index chosen" if config.num_seeds > 1 else ""
        scenarios = "" if config.env == "mixture" else f" --scenarios {config.env}"
        print(f"against the planners, with GIFs: jaxplan evaluate --policy {run_dir}{member} "
              f"--policy velocity_obstacle --policy dynamic_window{scenarios} --episodes 200 --video 2 "
              f"--out results/{os.path.basename(os.path.normpath(run_dir))}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
