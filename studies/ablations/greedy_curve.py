"""`python -m studies.ablations.greedy_curve RUN_DIR...`: every saved step of every seed, greedy, on validation.

A run's end-of-run check judges its last iterate only. This asks how much the greedy policy moves from one
save to the next (a run saves its parameters every `checkpoint_every` env steps): each params file of each
seed plays the same validation episodes of each scenario the run's own check plays. One compiled rollout per
scenario serves every step and seed. Validation only: the curve is for design choices (how long to train,
which save to keep), never a final figure.
"""

from __future__ import annotations

import argparse
import json
import sys

from jaxplan import provenance
from jaxplan.cli.common import OneLineParser
from jaxplan.deploy import run_policy as policy
from jaxplan.evaluation import rollouts, splits
from jaxplan.training import checkpoint
from jaxplan.training.validation import evaluation_scenarios, greedy_rollout


def curve(run_dir: str, episodes: int, seeds: list[int] | None = None, average: bool | None = None) -> dict:
    """{"steps": [...], "seed_0": {scenario: [success rate per step]}, ...} for one run folder, for the
    seed indices `seeds` (None: every one); `average` as in `jaxplan.deploy.run_policy.load` (None: what the run
    plays)."""
    first = policy.load(run_dir, average=average)
    average = first.average  # what the run plays, when not asked
    steps = checkpoint.params_steps(first.params_dir)
    seeds = list(range(first.members)) if seeds is None else seeds
    for seed in seeds:
        if not 0 <= seed < first.members:
            raise ValueError(f"--seeds: {run_dir} has seed indices 0..{first.members - 1}, got {seed}")
    result: dict = {"steps": steps, "episodes": episodes, "played": "average" if average else "last_iterate",
                    **{f"seed_{s}": {} for s in seeds}}
    # Each save read once, whatever the number of scenarios.
    saves = {(seed, step): policy.load(run_dir, seed_index=seed, at_step=step, average=average).params
             for seed in seeds for step in steps}
    for scenario, (env, env_params) in evaluation_scenarios(first.trainer).items():
        play = greedy_rollout(first.trainer, env, env_params, episodes)
        key = splits.scenario_key("validation", scenario)
        for seed in seeds:
            rates = [rollouts.summarise(play(saves[seed, step], key), dt=float(env_params.dt))["success_rate"]
                     for step in steps]
            result[f"seed_{seed}"][scenario] = rates
            print(f"{run_dir} seed {seed} {scenario}: " + " ".join(f"{r:.2f}" for r in rates), flush=True)
    return result


def main(argv: list[str] | None = None) -> int:
    parser = OneLineParser(prog="python -m studies.ablations.greedy_curve", description=__doc__.splitlines()[0],
                           formatter_class=argparse.ArgumentDefaultsHelpFormatter)
    parser.add_argument("runs", nargs="+", metavar="RUN_DIR", help="run folders with params files")
    parser.add_argument("--episodes", type=int, default=200, help="validation episodes per scenario and save")
    parser.add_argument("--seeds", type=lambda text: [int(v) for v in text.split(",")], default=None,
                        metavar="I,J", help="seed indices to play (default: every one)")
    parser.add_argument("--last-iterate", action="store_true",
                        help="play the last iterate (params/) of runs that keep an average (TrainConfig.params_ema)")
    parser.add_argument("--out", required=True, help="JSON file of the curves")
    args = parser.parse_args(argv)
    if args.episodes < 1:
        parser.error(f"--episodes must be >= 1, got {args.episodes}")
    try:
        runs = {run: curve(run, args.episodes, args.seeds, average=False if args.last_iterate else None)
                for run in args.runs}
    except ValueError as error:
        print(f"python -m studies.ablations.greedy_curve: {error}", file=sys.stderr)
        return 2
    record = {"split": "validation", "seed": splits.VALIDATION_SEED, "provenance": provenance.provenance(),
              "runs": runs}
    with open(args.out, "w") as f:
        json.dump(record, f, indent=1)
    print(f"curves written to {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
