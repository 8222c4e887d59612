"""`jaxplan sweep` (`python -m jaxplan.sweep`): train a grid of settings of the traced knobs in one program.

    jaxplan sweep --preset pqn --set learning_rate=1e-4,3e-4,1e-3 --set gamma=0.97,0.99
    jaxplan sweep --resume sweeps/pqn-20261215-140000

Every flag of `jaxplan train` sets the shared config; `jaxplan.training.sweep` tells what a sweep
folder holds.
"""

from __future__ import annotations

import json
import os
import sys

import jax

from jaxplan.agents.common import TRACED_FIELDS
from jaxplan.agents.config import read_config
from jaxplan.cli import train as train_cli
from jaxplan.cli.common import ENDED_EARLY, ended_early, fail, releasing
from jaxplan.training import checkpoint, distributed, loop, memory, run_folder
from jaxplan.training.sweep import grid, keep_average_if_swept, member_inputs, parse_set, write_outputs


def build_parser():
    parser = train_cli.build_parser()
    parser.prog, parser.description = "jaxplan sweep", __doc__.splitlines()[0]
    parser.add_argument("--set", action="append", default=[], metavar="NAME=V1,V2",
                        help=f"values of one traced knob ({', '.join(TRACED_FIELDS)}, or env.FIELD for a "
                             "traced EnvParams field); the grid is every combination")
    return parser


def main(argv: list[str] | None = None) -> int:
    return releasing(_run, build_parser().parse_args(argv))  # the sweep folder's lock goes however it ends


def _run(args, held: list) -> int:
    try:
        if args.resume:
            sweep_dir = args.resume
            config = read_config(sweep_dir)
            train_cli.check_resume_flags(args, config)
            mesh = train_cli.join_devices(args)
            if jax.process_index() == 0:  # one writer per folder
                held.append(run_folder.hold(sweep_dir))
            trainer = distributed.sharded_trainer(config, mesh)
            with open(os.path.join(sweep_dir, "sweep.json")) as f:
                settings = json.load(f)["settings"]
        else:
            if not args.set:
                raise ValueError("--set: give at least one knob to sweep")
            sets = [parse_set(text) for text in args.set]
            config = keep_average_if_swept(train_cli.config_from_args(args), sets)
            mesh = train_cli.join_devices(args)
            trainer = distributed.sharded_trainer(config, mesh)
            settings = grid(config, sets, trainer.env_params)
            sweep_dir = run_folder.default_run_dir(config, root="sweeps")
            if jax.process_index() == 0:
                run_folder.check_new_run_dir(sweep_dir, args.overwrite, remove=False)
                held.append(run_folder.hold(sweep_dir))
                run_folder.check_new_run_dir(sweep_dir, args.overwrite)
    except (ValueError, OSError) as error:
        return fail(error)
    if not args.resume and jax.process_index() == 0:  # sweep.json first: config.json makes the folder a run's
        checkpoint.write_atomic(os.path.join(sweep_dir, "sweep.json"), json.dumps({"settings": settings, "members": [
            {"member": i * config.num_seeds + s, "setting": i, "seed_index": s}
            for i in range(len(settings)) for s in range(config.num_seeds)]}, indent=2).encode())
        run_folder.write_config(sweep_dir, config)
    print(f"sweep folder: {sweep_dir} ({len(settings)} settings x {config.num_seeds} seed(s) in one program)",
          file=sys.stderr)
    keys, hypers = member_inputs(config, settings, trainer.env_params)
    try:
        results = loop.train(config, sweep_dir, resume=bool(args.resume), trainer=trainer, keys=keys, hypers=hypers,
                              mesh=mesh, stop_on_divergence=False)  # a diverging setting is one of the results
    except ENDED_EARLY as error:
        return ended_early(error, sweep_dir, "sweep")
    except memory.TooLarge as error:
        if not args.resume and jax.process_index() == 0:
            run_folder.forget_new_run(sweep_dir)
        return fail(error)
    if jax.process_index() != 0:
        return 0
    for row in write_outputs(sweep_dir, config, settings, results):
        print(f"{row['label']}: validation success {100 * row['mean_success']:.1f}%")
    print(f"summary in {os.path.join(sweep_dir, 'summary.md')}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
