"""Where each member of a run fails, on the validation episodes: stall or collision, how far along, among what.

    python studies/recipe/diagnose.py --run docs/runs/mixture-pqn-rerun --out studies/recipe/diagnosis.json

For every member and suite scenario, the member plays the split's first `--episodes` episodes (the
ones `jaxplan evaluate` plays, `rollouts.record`), and each failure is described: timeout (a stall)
or collision, the share of the start-to-goal distance covered when it ended, the obstacles within
1.5 m of the robot then, and for collisions the episode step. The training curve comes from the
run's metrics.csv (pooled over the mixture: the trainer logs no per-scenario figures): each member's
success at every log, its best, its last, and epsilon when its success first passed 50% and 80%.
Validation only: the test split is refused.
"""

from __future__ import annotations

import argparse
import csv
import json
import os
import sys

import jax
import numpy as np

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__)))))
from jaxplan.deploy import methods  # noqa: E402
from jaxplan.evaluation import rollouts, splits, suite  # noqa: E402
from jaxplan.provenance import provenance  # noqa: E402
from jaxplan.world.registry import evaluation_suite  # noqa: E402

NEAR = 1.5  # m, centre to centre: the obstacles counted as around the robot when an episode ended


def failures(method: suite.Method, scenario: str, episodes: int) -> dict:
    """One member on one scenario: outcome counts, and each failure's kind, progress and surroundings."""
    env, params = suite.make_for(method, scenario)
    steps = int(params.max_steps)
    trajectory = jax.jit(lambda p, key: rollouts.record(env, params, method.make_policy(p, params), key, episodes,
                                                        steps))(method.policy_params,
                                                                splits.scenario_key("validation", scenario))
    t = jax.tree.map(np.asarray, trajectory)
    last = np.maximum(t.live.sum(0) - 1, 0)  # the index of each episode's last state
    index = np.arange(episodes)
    end = t.robot_pos[last, index]
    start = t.robot_pos[0]
    progress = 1 - np.linalg.norm(t.goal - end, axis=-1) / np.maximum(np.linalg.norm(t.goal - start, axis=-1), 1e-6)
    gaps = np.linalg.norm(t.obstacle_pos[last, index] - end[:, None], axis=-1)
    near = np.sum((gaps < NEAR) & t.obstacle_active[last, index], axis=-1)
    timeout = ~t.success & ~t.collision
    rows = [{"episode": int(i), "kind": "collision" if t.collision[i] else "stall", "step": int(last[i]),
             "progress": round(float(progress[i]), 3), "obstacles_near": int(near[i])}
            for i in np.flatnonzero(~t.success)]
    def describe(mask: np.ndarray) -> dict:
        median = lambda x: round(float(np.median(x[mask])), 3) if mask.any() else None  # noqa: E731
        return {"count": int(mask.sum()), "progress_median": median(progress), "obstacles_near_median": median(near)}

    return {"episodes": episodes, "success_rate": float(t.success.mean()),
            "collision": describe(t.collision), "stall": describe(timeout), "failures": rows}


def _first_epsilon(epsilon: np.ndarray, success: np.ndarray, level: float) -> float | None:
    """Epsilon at the first log whose success reached `level` (None if none did)."""
    return float(epsilon[np.argmax(success >= level)]) if np.any(success >= level) else None


def curve(run_dir: str) -> dict:
    """Each member's pooled training success and epsilon per log line of metrics.csv."""
    with open(os.path.join(run_dir, "metrics.csv")) as f:
        rows = list(csv.DictReader(f))
    members: dict[int, list] = {}
    for row in rows:
        members.setdefault(int(row["seed"]), []).append(
            (int(row["env_steps"]), float(row["epsilon"]), float(row["success_rate"] or "nan"),
             float(row["mean_q"] or "nan")))
    out = {}
    for seed, points in members.items():
        steps, eps, success, q = map(np.asarray, zip(*points))
        out[str(seed)] = {"env_steps": steps.tolist(), "success": [round(x, 4) for x in success],
                          "epsilon": [round(x, 4) for x in eps], "mean_q": [round(x, 3) for x in q],
                          "best_success": float(np.nanmax(success)), "last_success": float(success[-1]),
                          "epsilon_at_50": _first_epsilon(eps, success, 0.5),
                          "epsilon_at_80": _first_epsilon(eps, success, 0.8)}
    return out


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--run", required=True, help="a run folder with its params kept")
    parser.add_argument("--episodes", type=int, default=200)
    parser.add_argument("--out", required=True)
    args = parser.parse_args(argv)
    first = methods.learned_method(args.run, 0)
    members = first.source["members"]
    scenarios = evaluation_suite()
    result = {"run": args.run, "split": "validation", "seed": splits.VALIDATION_SEED, "episodes": args.episodes,
              "scenarios": list(scenarios), "members": {}, "curves": curve(args.run),
              "command": "python studies/recipe/diagnose.py " + " ".join(argv or sys.argv[1:])}
    for member in range(members):
        method = first if member == 0 else methods.learned_method(args.run, member)
        result["members"][str(member)] = {s: failures(method, s, args.episodes) for s in scenarios}
        print(f"member {member}: " + ", ".join(f"{s} {100 * r['success_rate']:.1f}%"
                                              for s, r in result["members"][str(member)].items()), flush=True)
    result["provenance"] = provenance()
    os.makedirs(os.path.dirname(os.path.abspath(args.out)), exist_ok=True)
    from jaxplan.training.checkpoint import write_atomic

    write_atomic(args.out, json.dumps(result, indent=1).encode())
    return 0


if __name__ == "__main__":
    sys.exit(main())
