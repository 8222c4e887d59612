"""A run's metrics: one row per seed and chunk, kept as metrics.jsonl (the record) and metrics.csv."""

from __future__ import annotations

import csv
import functools
import io
import json
import os

import numpy as np

from jaxplan.training import checkpoint

METRIC_FIELDS = ("env_steps", "seed", "wall_s", "steps_per_s", "epsilon", "loss", "mean_q", "episodes",
                 "episode_return", "episode_length", "success_rate", "collision_rate", "timeout_rate", "updates",
                 "teacher_agreement")


def chunk_rows(metrics: dict, env_steps: int, wall_s: float, steps_per_s: float, updates: np.ndarray,
               components: tuple[str, ...] = ()) -> list[dict]:
    """One metrics row per seed from a chunk's stacked per-iteration metrics (seed, iteration); with a
    mixture's `components`, each one's episodes, success rate and mean return as `episodes/NAME`,
    `success_rate/NAME` and `episode_return/NAME` (None where none ended)."""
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
        if components:
            counts = m["component_episodes"].sum(0)
            successes, returns = m["component_successes"].sum(0), m["component_return_sum"].sum(0)
            for i, name in enumerate(components):
                count = int(counts[i])
                rows[-1].update({f"episodes/{name}": count,
                                 f"success_rate/{name}": float(successes[i] / count) if count else None,
                                 f"episode_return/{name}": float(returns[i] / count) if count else None})
    return rows


def _per_episode(metrics: dict, episodes: int, name: str) -> float | None:
    return float(metrics[name].sum() / episodes) if episodes else None


def mean_over_seeds(rows: list[dict], name: str) -> float | None:
    values = [r[name] for r in rows if r[name] is not None]
    return float(np.mean(values)) if values else None


def write_metrics(run_dir: str, rows: list[dict]) -> None:
    """metrics.jsonl (the record) and metrics.csv (for spreadsheets), rewritten whole, atomically."""
    text = io.StringIO()
    _csv(text, rows)
    lines = "".join(json.dumps(r) + "\n" for r in rows)
    checkpoint.write_atomic(os.path.join(run_dir, "metrics.jsonl"), lines.encode())
    checkpoint.write_atomic(os.path.join(run_dir, "metrics.csv"), text.getvalue().encode())


def _csv(f, rows: list[dict]) -> None:
    # A mixture's per-component columns after the common ones (a run resumed from older code gains them midway).
    extra = dict.fromkeys(k for row in rows for k in row if k not in METRIC_FIELDS)
    writer = csv.DictWriter(f, fieldnames=[*METRIC_FIELDS, *extra])
    writer.writeheader()
    writer.writerows(rows)


def read_metrics(run_dir: str) -> list[dict]:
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
