"""`python -m studies.sensing.tune_trackers`: choose each planner's tracker gains per sensing level, on validation.

Each planner keeps the parameters tuned on perfect perception (`jaxplan.evaluation.planners.TUNED`); what is
chosen here is the alpha-beta tracker it reads (`jaxplan.evaluation.perception`): gains, gate and confirmation,
separately for every noisy level of `jaxplan.world.sensing.LEVELS`, as a robotics engineer who knows
their sensor would. Every grid point and level runs the same validation episodes of every suite
scenario (never the test split), all in one vmapped program per planner and scenario. The score
is the mean success over scenarios, ties to the smaller mean deviation, as in
`studies.planners.tune_planners`. Writes docs/tracker_tuning.json; `jaxplan.evaluation.perception.TUNED` holds the
choice
(a test checks the two agree).
"""

from __future__ import annotations

import json
import sys
import time

import jax
import jax.numpy as jnp
import numpy as np

from jaxplan import provenance
from jaxplan.evaluation import perception, planners, rollouts, splits
from jaxplan.evaluation.tuning import choose, grid_points, stack_points
from jaxplan.world import sensing
from jaxplan.world.registry import evaluation_suite, make
from studies.planners.tune_planners import parse_tuning_args

GRID: dict[str, tuple[float, ...]] = dict(alpha=(0.4, 0.7, 1.0), beta=(0.1, 0.3, 1.0), gate=(0.5, 1.5),
                                          confirm_hits=(1.0, 2.0))
"""alpha = beta = 1 is no filtering at all (the report as the position, the difference of the last two
as the velocity); the rest are the usual choices for a constant-velocity target."""
NOISY_LEVELS = tuple(level for level in sensing.LEVELS if level != "none")
SCENARIOS = evaluation_suite()
TUNABLE = tuple(planners.TUNED)


def evaluate_grid(name: str, points: list[dict[str, float]], scenario: str, episodes: int) -> dict:
    """Success and mean deviation, each (levels, points), of planner `name` at every level and grid point."""
    env, base = make(scenario, max_sensing_latency=sensing.MAX_LATENCY)
    levels = sensing.stacked_levels(list(NOISY_LEVELS))
    stacked = stack_points(points)
    planner = planners.PLANNERS[name]
    key = splits.scenario_key("validation", scenario)

    def one(level, gains):
        params = base.replace(**level)
        tracker = perception.make_alpha_beta(**gains)
        return rollouts.rollout(env, params, planners.tracked_planner_policy(planner, params, tracker), key,
                                  episodes)

    stats = jax.jit(jax.vmap(jax.vmap(one, in_axes=(None, 0)), in_axes=(0, None)))(levels, stacked)
    return {"success": np.asarray(jnp.mean(stats.success, -1)),
            "deviation": np.asarray(jnp.mean(stats.deviation_mean, -1))}


def tune(name: str, episodes: int) -> dict:
    points = grid_points(GRID)
    per_scenario = {scenario: evaluate_grid(name, points, scenario, episodes) for scenario in SCENARIOS}
    return {level: choose(points, {scenario: {"success": r["success"][index], "deviation": r["deviation"][index]}
                                   for scenario, r in per_scenario.items()})
            for index, level in enumerate(NOISY_LEVELS)}


def main(argv: list[str] | None = None) -> int:
    parsed = parse_tuning_args("python -m studies.sensing.tune_trackers", __doc__, "docs/tracker_tuning.json", TUNABLE,
                               argv)
    if parsed is None:
        return 2
    args, names = parsed
    results = {"split": "validation", "validation_seed": splits.VALIDATION_SEED, "episodes_per_scenario":
               args.episodes, "scenarios": list(SCENARIOS), "levels": {k: sensing.LEVELS[k] for k in NOISY_LEVELS},
               "grid": GRID, "planners": {}, "provenance": provenance.provenance()}
    for name in names:
        started = time.perf_counter()
        results["planners"][name] = tune(name, args.episodes)
        summary = {level: (r["chosen"], r["chosen_mean_success"]) for level, r in results["planners"][name].items()}
        print(f"{name}: {summary} ({time.perf_counter() - started:.0f} s)", flush=True)
    with open(args.out, "w") as f:
        json.dump(results, f, indent=1)
    return 0


if __name__ == "__main__":
    sys.exit(main())
