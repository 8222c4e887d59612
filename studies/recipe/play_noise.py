"""`python -m studies.recipe.play_noise`: a run's members played with a little epsilon-greedy noise, on validation.

    python -m studies.recipe.play_noise --run studies/recipe/check-long --epsilon 0.02 \
        --out studies/recipe/play-noise

The check of the longer recipe passes the trap in more than 99 training episodes in 100 (epsilon at its floor,
0.02) and greedily in at most 94: a greedy deadlock. This plays every member of a kept check with its action
replaced by a uniform one with probability `--epsilon` (`rollouts.epsilon_greedy_policy`, the draws from each
episode's own keys) on the first `--episodes` validation episodes of every suite scenario, the episodes the
check's greedy figures come from, so each cell pairs with its greedy cell and with the planners' record.
Validation only. Writes results.json (per epsilon, member and scenario `rollouts.summarise`'s figures).
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time

from jaxplan import provenance
from jaxplan.cli.common import OneLineParser, fail
from jaxplan.deploy import methods
from jaxplan.evaluation import rollouts, suite
from jaxplan.training.checkpoint import write_atomic


def noisy(method: suite.Method, epsilon: float) -> suite.Method:
    """`method` played epsilon-greedy: its action replaced by a uniform one with probability `epsilon`."""
    def make_policy(policy_params, params):
        return rollouts.epsilon_greedy_policy(method.make_policy(policy_params, params), epsilon,
                                              int(params.num_actions))

    return method._replace(label=f"{method.label}+epsilon{epsilon}", make_policy=make_policy,
                           source={**method.source, "play_epsilon": epsilon})


def play(run: str, epsilons: list[float], episodes: int, scenarios: list[str]) -> dict:
    members = methods.parse_policies(run, "all")  # every member's greedy method, each loaded once
    results: dict = {"run": run, "episodes": episodes, "scenarios": scenarios, "split": "validation",
                     "epsilons": {}}
    for epsilon in epsilons:
        by_member = results["epsilons"][str(epsilon)] = {}
        for member, greedy in enumerate(members):
            method = noisy(greedy, epsilon)
            cells = by_member[f"seed_{member}"] = {"source": method.source, "scenarios": {}}
            for scenario in scenarios:
                started = time.perf_counter()
                summary = suite.evaluate_scenario(method, scenario, episodes, "validation", speed=False)
                cells["scenarios"][scenario] = summary
                print(f"epsilon {epsilon} seed {member} {scenario}: success {summary['success_rate']:.3f} "
                      f"({time.perf_counter() - started:.0f} s)", file=sys.stderr, flush=True)
    results["provenance"] = provenance.provenance()
    return results


def build_parser() -> argparse.ArgumentParser:
    parser = OneLineParser(prog="python -m studies.recipe.play_noise", description=__doc__.splitlines()[0])
    parser.add_argument("--run", required=True, help="a run folder (a kept check) with every member's parameters")
    parser.add_argument("--epsilon", type=float, action="append", required=True,
                        help="the chance of a uniform action at each step, in [0, 1] (repeat for more)")
    parser.add_argument("--episodes", type=int, default=200, help="validation episodes per scenario (>= 2)")
    parser.add_argument("--scenarios", default="all", help=f"comma-separated, or all ({', '.join(suite.SUITE)})")
    parser.add_argument("--out", required=True, help="folder for results.json")
    return parser


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    try:
        scenarios = suite.parse_scenarios(args.scenarios)
        if args.episodes < 2:
            raise ValueError(f"--episodes must be >= 2, got {args.episodes}")
        for epsilon in args.epsilon:
            if not 0.0 <= epsilon <= 1.0:
                raise ValueError(f"--epsilon must be in [0, 1], got {epsilon}")
        results = play(args.run, args.epsilon, args.episodes, scenarios)
        os.makedirs(args.out, exist_ok=True)
        write_atomic(os.path.join(args.out, "results.json"), (json.dumps(results, indent=1) + "\n").encode())
    except (ValueError, OSError, json.JSONDecodeError) as error:
        return fail(error)
    print(f"{args.out}/results.json", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
