"""One grid tuner for every choice made on validation: points of a grid, stacked for a vmap, and the choice.

The planners' parameters, the trackers' gains and a learned policy's tracker are all chosen the same way:
every point plays the same validation episodes of every scenario, and the best mean success wins, ties
to the smaller mean deviation.
"""

from __future__ import annotations

import itertools

import jax
import jax.numpy as jnp
import numpy as np


def grid_points(grid: dict[str, tuple[float, ...]]) -> list[dict[str, float]]:
    return [dict(zip(grid, values)) for values in itertools.product(*grid.values())]


def stack_points(points: list[dict[str, float]]) -> dict[str, jax.Array]:
    """The points' values, each field stacked to (len(points),) float32, for a vmap over the grid."""
    return {k: jnp.asarray([p[k] for p in points], jnp.float32) for k in points[0]}


def choose(points: list[dict[str, float]], per_scenario: dict[str, dict[str, np.ndarray]]) -> dict:
    """The point with the best mean success over scenarios (ties to the smaller mean deviation), and every
    point's figures; `per_scenario` holds each scenario's (len(points),) success and deviation."""
    success = np.mean([r["success"] for r in per_scenario.values()], 0)
    deviation = np.mean([r["deviation"] for r in per_scenario.values()], 0)
    best = int(np.lexsort((deviation, -success))[0])
    return {
        "chosen": points[best],
        "chosen_mean_success": round(float(success[best]), 4),
        "grid": [{**point, "mean_success": round(float(s), 4), "mean_deviation_m": round(float(d), 4),
                  **{f"success_{k}": round(float(v["success"][i]), 4) for k, v in per_scenario.items()}}
                 for i, (point, s, d) in enumerate(zip(points, success, deviation))],
    }
