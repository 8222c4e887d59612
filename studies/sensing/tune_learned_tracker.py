"""`python -m studies.sensing.tune_learned_tracker`: the tracker a learned policy reads its tracks by, on validation.

    python -m studies.sensing.tune_learned_tracker --policy runs/mixture-pqn-rerun --seed-index ensemble --level medium

The planners' trackers were tuned per sensing level (`studies.sensing.tune_trackers`); a learned policy's `+tracks`
column (`studies.sensing.noise_study --tracks`) reads the tracks of an alpha-beta tracker too, and this gives it
the same chance: every point of `GRID` (and the tracker's defaults) plays the same validation episodes of every suite
scenario at one level, all points in one vmapped program per scenario, never the test split. The score is the
mean success over scenarios, ties to the smaller mean deviation, as for the planners. Writes a JSON record
(every point's per-scenario success) to --out; `noise_study --tracker-from` plays its choice at its level
(`--tracker` names gains for every level).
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
from jaxplan.cli.common import CHOSEN, ENSEMBLE, OneLineParser, add_member_argument, fail
from jaxplan.deploy import methods as method_specs
from jaxplan.evaluation import perception, rollouts, splits
from jaxplan.evaluation import suite as comparison
from jaxplan.evaluation.tuning import choose, grid_points, stack_points
from jaxplan.world import sensing
from studies.sensing import noise_study

GRID: dict[str, tuple[float, ...]] = dict(alpha=(0.4, 0.7, 1.0), beta=(0.1, 0.3), gate=(0.5, 1.5),
                                          confirm_hits=(2.0,))
"""A smaller grid than the planners' (`studies.sensing.tune_trackers.GRID`): a network's rollout costs more than a
planner's; confirm_hits stays at its default 2, which three of the four planners' medium choices share."""


def candidate_points() -> list[dict[str, float]]:
    """The tracker's defaults first, then `GRID`."""
    defaults = {k: float(v) for k, v in perception.DEFAULT_GAINS.items()}
    return [defaults] + [p for p in grid_points(GRID) if p != defaults]


def evaluate_points(method: comparison.Method, points: list[dict[str, float]], scenario: str, level: str,
                    episodes: int) -> dict[str, np.ndarray]:
    """Success and mean deviation, each (len(points),), of `method` reading its tracks at every point."""
    env, base = comparison.make_for(method, scenario, max_sensing_latency=sensing.MAX_LATENCY)
    params = base.replace(**jax.tree.map(lambda x: x[0], sensing.stacked_levels([level])))
    stacked = stack_points(points)
    key = splits.scenario_key("validation", scenario)

    def one(policy_params, gains):
        policy = perception.tracked_image_policy(method.make_policy(policy_params, params), env.observe, params,
                                                    perception.make_alpha_beta(**gains))
        return rollouts.rollout(env, params, policy, key, episodes)

    stats = jax.jit(jax.vmap(one, in_axes=(None, 0)))(method.policy_params, stacked)
    return {"success": np.asarray(jnp.mean(stats.success, -1)),
            "deviation": np.asarray(jnp.mean(stats.deviation_mean, -1))}


def build_parser() -> OneLineParser:
    parser = OneLineParser(prog="python -m studies.sensing.tune_learned_tracker", description=__doc__.splitlines()[0])
    parser.add_argument("--policy", required=True, help="a run folder")
    add_member_argument(parser, allowed=(CHOSEN, ENSEMBLE), default=CHOSEN)
    parser.add_argument("--level", default="medium", help=f"a noisy sensing level ({', '.join(sensing.LEVELS)})")
    parser.add_argument("--episodes", type=int, default=100, help="validation episodes per scenario and point")
    parser.add_argument("--out", default="results/learned_tracker.json")
    return parser


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    try:
        if args.level == "none":
            raise ValueError("--level must be a noisy level: at none a learned policy reads the truth")
        sensing.level_overrides(args.level)
        if args.episodes < 2:
            raise ValueError(f"--episodes must be >= 2, got {args.episodes}")
        method = method_specs.parse_policy(args.policy, noise_study._member_index(args.policy, args.seed_index))
        if "planner" in method.source:
            raise ValueError(f"--policy must be a run folder, got planner {args.policy!r}")
        if comparison.reads_tracks(method):
            raise ValueError(f"--policy {args.policy} was trained on its world's own tracks (sensing_tracker 1): its "
                             "tracker is part of the policy, set by the run's tracker_* fields, not a second filter")
    except (ValueError, OSError, json.JSONDecodeError) as error:
        return fail(error)
    points = candidate_points()
    per_scenario = {}
    for scenario in comparison.SUITE:
        started = time.perf_counter()
        per_scenario[scenario] = evaluate_points(method, points, scenario, args.level, args.episodes)
        print(f"{method.label} {scenario}: success {[round(float(v), 3) for v in per_scenario[scenario]['success']]} "
              f"({time.perf_counter() - started:.0f} s)", file=sys.stderr, flush=True)
    choice = choose(points, per_scenario)
    record = {"split": "validation", "validation_seed": splits.VALIDATION_SEED, "episodes_per_scenario": args.episodes,
              "level": args.level, "level_values": sensing.LEVELS[args.level], "scenarios": list(comparison.SUITE),
              "method": method.label, "source": method.source, "grid": GRID,
              "chosen": choice["chosen"], "chosen_mean_success": choice["chosen_mean_success"],
              "points": choice["grid"], "provenance": provenance.provenance()}
    os.makedirs(os.path.dirname(args.out) or ".", exist_ok=True)
    with open(args.out, "w") as f:
        json.dump(record, f, indent=1)
    print(f"{method.label}: chosen {choice['chosen']} (mean success {choice['chosen_mean_success']:.3f}; defaults "
          f"{choice['grid'][0]['mean_success']:.3f})")
    return 0


if __name__ == "__main__":
    sys.exit(main())
