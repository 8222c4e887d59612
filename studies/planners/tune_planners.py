"""`python -m studies.planners.tune_planners`: choose each classical planner's parameters on the validation split.

Every grid point runs the same validation episodes of every suite scenario (`jaxplan.evaluation.splits`;
never the test split). The score is the success rate averaged over scenarios;
ties go to the smaller mean deviation. The grid is vmapped, so each planner compiles once
per scenario. Writes the whole table and the choice to docs/planner_tuning.json; the
choice is what `jaxplan.evaluation.planners.TUNED` holds (a test checks the two agree).
"""

from __future__ import annotations

import json
import os
import sys
import time

import jax
import jax.numpy as jnp
import numpy as np

from jaxplan import provenance
from jaxplan.cli.common import OneLineParser
from jaxplan.evaluation import planners, rollouts, splits
from jaxplan.evaluation.tuning import choose, grid_points, stack_points
from jaxplan.world.registry import evaluation_suite, make

GRIDS: dict[str, dict[str, tuple[float, ...]]] = {
    "potential_field": dict(repulsion=(0.03, 0.1, 0.25, 0.5), influence=(1.0, 1.5, 2.5, 3.5),
                            lookahead=(2.0, 3.0, 4.0, 5.0)),
    "vortex_field": dict(repulsion=(0.25, 0.5, 1.0), influence=(3.5, 5.0, 7.0), lookahead=(2.0, 3.0, 4.5),
                         vortex=(0.5, 1.0, 2.0)),
    "velocity_obstacle": dict(horizon=(2.0, 3.0, 4.0, 6.0), lookahead=(3.0, 5.0, 8.0, 12.0)),
    "dynamic_window": dict(horizon=(7.0, 10.0, 14.0), clearance_weight=(0.25, 0.5, 1.0), path_weight=(0.0,),
                           lookahead=(5.0, 8.0, 12.0)),
}
"""Grown over passes, each extending the last past the edges its choice sat on: four passes on the
earlier suite (one fixed trap and head_on_exact), then, on 2026-12-15 with the varied trap and the
seven stochastic scenarios, one more for the choices that had moved onto an edge (vortex influence
and look-ahead, velocity-obstacle horizon, dynamic-window horizon and look-ahead). Which choices
still sit on an edge is computed from the record (`studies.report.tuning_edges`) and stated in the
README."""
SCENARIOS = evaluation_suite()


def evaluate_grid(name: str, points: list[dict[str, float]], scenario: str, episodes: int) -> dict:
    """Success rate and mean deviation (each (len(points),)) of planner `name` at every grid point."""
    env, params = make(scenario)
    stacked = stack_points(points)

    def one(values):
        planner = planners.FACTORIES[name](**values)
        return rollouts.rollout(env, params, planners.planner_policy(planner, params), key, episodes)

    key = splits.scenario_key("validation", scenario)
    stats = jax.jit(jax.vmap(one))(stacked)
    return {"success": np.asarray(jnp.mean(stats.success, -1)),
            "deviation": np.asarray(jnp.mean(stats.deviation_mean, -1))}


def tune(name: str, episodes: int) -> dict:
    points = grid_points(GRIDS[name])
    per_scenario = {scenario: evaluate_grid(name, points, scenario, episodes) for scenario in SCENARIOS}
    return choose(points, per_scenario)


def parse_tuning_args(prog: str, doc: str, out: str, tunable, argv: list[str] | None):
    """(args, planner names) of a tuning command's flags, or None after a one-line error."""
    parser = OneLineParser(prog=prog, description=doc.splitlines()[0])
    parser.add_argument("--episodes", type=int, default=100, help="validation episodes per scenario and grid point")
    parser.add_argument("--out", default=out)
    parser.add_argument("--planners", default=",".join(tunable), help="comma-separated names")
    args = parser.parse_args(argv)
    names = args.planners.split(",")
    if any(n not in tunable for n in names) or args.episodes < 1:
        sys.stderr.write(f"error: --planners must be among {', '.join(tunable)} and --episodes >= 1\n")
        return None
    return args, names


def main(argv: list[str] | None = None) -> int:
    parsed = parse_tuning_args("python -m studies.planners.tune_planners", __doc__, "docs/planner_tuning.json", GRIDS,
                               argv)
    if parsed is None:
        return 2
    args, names = parsed
    results = {"split": "validation", "validation_seed": splits.VALIDATION_SEED,
               "episodes_per_scenario": args.episodes, "scenarios": list(SCENARIOS), "planners": {},
               "provenance": provenance.provenance()}
    if os.path.exists(args.out):  # tune some planners again, keep the others' records
        with open(args.out) as f:
            earlier = json.load(f)
        same = ("validation_seed", "episodes_per_scenario", "scenarios")
        if all(earlier.get(k) == results[k] for k in same):
            results["planners"] = earlier["planners"]
    for name in names:
        started = time.perf_counter()
        results["planners"][name] = tune(name, args.episodes)
        print(f"{name}: {results['planners'][name]['chosen']} mean success "
              f"{results['planners'][name]['chosen_mean_success']:.3f} ({time.perf_counter() - started:.0f} s)")
    with open(args.out, "w") as f:
        json.dump(results, f, indent=1)
    return 0


if __name__ == "__main__":
    sys.exit(main())
