"""The comparison: methods (learned or planners) on the same held-out episodes of every suite scenario.

A `Method` is a policy family and the arrays it is evaluated with; `evaluate_scenario` plays it on a
split's episodes of one scenario, `head_on_grid` on the deterministic head-on cases, `write_videos`
films some of the episodes it counted. `markdown`, `write_results` and `merge` make and join the
results files of `python -m jaxplan.evaluate` (`jaxplan.cli.evaluate`).
"""

from __future__ import annotations

import dataclasses
import json
import os
import time
from collections.abc import Callable
from typing import Any, NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from jaxplan import provenance
from jaxplan.evaluation import planners, rollouts, splits, video
from jaxplan.world import scenarios
from jaxplan.world.params import EnvParams
from jaxplan.world.registry import evaluation_suite, make

SUITE = evaluation_suite()


def parse_scenarios(text: str) -> list[str]:
    """A `--scenarios` value: `all` (the suite) or comma-separated suite names; ValueError naming the allowed ones."""
    chosen = list(SUITE) if text == "all" else text.split(",")
    unknown = [s for s in chosen if s not in SUITE]
    if unknown:
        raise ValueError(f"--scenarios: unknown {unknown}; allowed: {', '.join(SUITE)}")
    return chosen


HEAD_ON_SPEEDS = (0.4, 0.7, 1.0)  # m/s of the ball in the head-on grid


HEAD_ON_DELAYS = (0.0, 1.0, 2.0, 3.0)  # s between the robot's start and the ball's


VIDEO_CANDIDATES = 64  # the first this many episodes are searched for successes and failures to film


class Method(NamedTuple):
    """A policy family and the arrays it is evaluated with (passed to jit, never baked in)."""

    label: str
    reads: str  # what it observes
    make_policy: Callable[[Any, EnvParams], rollouts.Policy]
    policy_params: Any
    source: dict
    # A learned policy's image fields (SENSOR_FIELDS) from its run's env_overrides: it is evaluated on the
    # scenario's world, rewards and sensing, drawn as the image it was trained to read.
    sensor: tuple = ()


def make_for(method: Method, scenario: str, **overrides: Any) -> tuple[Any, EnvParams]:
    """The scenario's env and params as `method` plays it: drawn with the method's own sensor fields."""
    return make(scenario, **overrides, **dict(method.sensor))


def planner_method(name: str) -> Method:
    planner = planners.PLANNERS[name]
    return Method(name, "true state", lambda _, params: planners.planner_policy(planner, params), None,
                  {"planner": name, "parameters": planners.TUNED.get(name, {})})


def reads_tracks(method: Method) -> bool:
    """Whether `method`'s own world draws its image from the robot's tracker (EnvParams.sensing_tracker 1)."""
    return float(dict(method.sensor).get("sensing_tracker", 0.0)) > 0


def _rollout_fn(method: Method, env, params: EnvParams, episodes: int):
    return jax.jit(lambda policy_params, key: rollouts.rollout(
        env, params, method.make_policy(policy_params, params), key, episodes))


def decisions_per_second(method: Method, env, params: EnvParams, batch: int = 500, repeats: int = 5) -> float:
    """Policy decisions per second on `batch` reset states, observation included (median of `repeats`,
    the same for every method)."""
    # Jitted: run eagerly, op by op, the reset of 500 worlds takes longer than compiling it.
    states = jax.jit(jax.vmap(env.reset_env, in_axes=(0, None)))(jax.random.split(jax.random.key(0), batch), params)
    keys = jax.random.split(jax.random.key(1), batch)
    def decide(policy_params, keys, states):
        chosen = rollouts.as_recurrent(method.make_policy(policy_params, params))
        obs = jax.vmap(env.observe, in_axes=(0, None))(states, params)
        return chosen.step(keys, obs, states, chosen.init(states))[0]

    decide = jax.jit(decide)
    decide(method.policy_params, keys, states).block_until_ready()
    seconds = []
    for _ in range(repeats):
        started = time.perf_counter()
        decide(method.policy_params, keys, states).block_until_ready()
        seconds.append(time.perf_counter() - started)
    return batch / float(np.median(seconds))


def evaluate_scenario(method: Method, scenario: str, episodes: int, split: str, speed: bool = True) -> dict:
    """`method` on `episodes` episodes of `scenario` from `split`; `speed` adds its decisions per second
    (a second compile)."""
    env, params = make_for(method, scenario)
    stats = _rollout_fn(method, env, params, episodes)(method.policy_params, splits.scenario_key(split, scenario))
    summary = rollouts.summarise(stats, dt=float(params.dt))
    if speed:
        summary["decisions_per_s"] = round(decisions_per_second(method, env, params), 1)
    return summary


def head_on_grid(method: Method, speeds=HEAD_ON_SPEEDS, delays=HEAD_ON_DELAYS) -> list[dict]:
    """One deterministic head-on episode per (ball speed, start delay), all cells in one vmapped program.

    The cell (obstacle_speed_max, 0 s) is the registered `head_on_exact`. Nothing random is
    left in these episodes, so they are reported pass or fail, never as rates with intervals.
    """
    env, params = make_for(method, "head_on_exact")
    cells = [(s, d) for s in speeds for d in delays]

    def cell(policy_params, speed, delay):
        placed = dataclasses.replace(env, scenario=lambda key, p: scenarios.head_on_delayed(p, speed, delay))
        return rollouts.rollout(placed, params, method.make_policy(policy_params, params), jax.random.key(0), 1)

    speed, delay = (jnp.asarray(v, jnp.float32) for v in zip(*cells))
    stats = jax.jit(jax.vmap(cell, in_axes=(None, 0, 0)))(method.policy_params, speed, delay)
    stats = jax.tree.map(lambda x: np.asarray(x)[:, 0], stats)
    outcome = np.where(stats.success, "success", np.where(stats.collision, "collision", "timeout"))
    return [{"speed_m_s": s, "delay_s": d, "outcome": str(outcome[i]),
             "deviation_max_m": round(float(stats.deviation_max[i]), 3),
             "min_clearance_m": round(float(stats.min_clearance[i]), 3)} for i, (s, d) in enumerate(cells)]


def write_videos(method: Method, scenario: str, split: str, count: int, candidates: int, out_dir: str) -> list[str]:
    """GIFs of up to `count` of the first `candidates` episodes, half successes and half failures
    where there are both, and a filmstrip PNG of the first; re-run step by step from the same keys
    the table counted."""
    env, params = make_for(method, scenario)
    trajectory = jax.jit(lambda pp: rollouts.record(env, params, method.make_policy(pp, params),
                                                      splits.scenario_key(split, scenario), candidates,
                                                      int(params.max_steps)))(method.policy_params)
    success, collision = np.asarray(trajectory.success), np.asarray(trajectory.collision)
    good, bad = np.flatnonzero(success), np.flatnonzero(~success)
    failures = min(len(bad), count // 2)
    successes = min(len(good), count - failures)
    chosen = list(good[:successes]) + list(bad[:min(len(bad), count - successes)])
    written = []
    name = method.label.replace(":", "_").replace("/", "_")
    for index in chosen:
        frames = video.draw_frames(trajectory, int(index), (float(params.arena_width), float(params.arena_height)),
                                   float(params.robot_radius))
        outcome = "success" if success[index] else ("collision" if collision[index] else "timeout")
        path = os.path.join(out_dir, f"{scenario}_{name}_ep{int(index)}_{outcome}.gif")
        video.write_gif(path, frames, fps=1 / float(params.dt))
        written.append(path)
        if len(written) == 1:
            video.write_filmstrip(path.removesuffix(".gif") + "_filmstrip.png", frames)
    return written


def _fmt(value: Any, digits: int = 2) -> str:
    return "-" if value is None else f"{value:.{digits}f}"


def describe_split(results: dict) -> str:
    return f"{results['split']} split (root seed {results['seed']}), {results['episodes']} episodes per scenario"


def markdown(results: dict) -> str:
    """One table per scenario, a row per method, and the deterministic head-on cases."""
    methods = results["methods"]
    lines = [describe_split(results) + ".", ""]
    header = ("| method | reads | success [95% CI] | collision | timeout | time to goal s | path ratio | "
              "deviation mean / RMS / max m | clearance mean / p5 m | intrusion | decisions/s |")
    for scenario in results["scenarios"]:
        lines += [f"### {scenario}", "", header, "|" + "---|" * 11]
        for label, method in methods.items():
            r = method["scenarios"].get(scenario)
            if r is None:
                continue
            low, high = r["success_ci95"]
            lines.append(
                f"| {label} | {method['reads']} | {r['success_rate']:.3f} [{low:.3f}, {high:.3f}] | "
                f"{r['collision_rate']:.3f} | {r['timeout_rate']:.3f} | {_fmt(r['time_to_goal_s'], 1)} | "
                f"{_fmt(r['path_length_ratio'], 3)} | {_fmt(r['deviation_mean_m'])} / {_fmt(r['deviation_rms_m'])} / "
                f"{_fmt(r['deviation_max_m'])} | {_fmt(r['clearance_min_mean_m'])} / {_fmt(r['clearance_min_p5_m'])} | "
                f"{r['intrusion_ratio']:.3f} | {r['decisions_per_s']:,.0f} |")
        lines.append("")
    grids = {label: m["head_on_grid"] for label, m in methods.items() if m.get("head_on_grid")}
    if grids:
        lines += ["### deterministic head-on cases: outcome (max deviation m) by ball speed and start delay", "",
                  "One episode per cell, nothing random in it: pass or fail, no interval. Speed 1 m/s at delay 0 s "
                  "is `head_on_exact`.", "",
                  "| method | speed m/s | " + " | ".join(f"delay {d:g} s" for d in HEAD_ON_DELAYS) + " |",
                  "|" + "---|" * (2 + len(HEAD_ON_DELAYS))]
        for label, grid in grids.items():
            for speed in sorted({c["speed_m_s"] for c in grid}):
                row = [c for c in grid if c["speed_m_s"] == speed]
                lines.append(f"| {label} | {speed:g} | " + " | ".join(
                    f"{'pass' if c['outcome'] == 'success' else c['outcome']} ({c['deviation_max_m']:.2f})"
                    for c in row) + " |")
        lines.append("")
    return "\n".join(lines)


def write_results(results: dict, out_dir: str) -> None:
    os.makedirs(out_dir, exist_ok=True)
    with open(os.path.join(out_dir, "results.json"), "w") as f:
        json.dump(results, f, indent=1)
    with open(os.path.join(out_dir, "results.md"), "w") as f:
        f.write(markdown(results))


def log_test_look(path: str, methods: list[Method], suite: list[str], episodes: int, out_dir: str) -> None:
    """Append what is about to be evaluated on the test split, and at which commit, to the test log."""
    entry = {"date": provenance.provenance()["date"], **provenance.commit(), "test_seed": splits.TEST_SEED,
             "episodes": episodes, "scenarios": suite, "out": out_dir,
             "policies": [{"label": m.label, **m.source} for m in methods]}
    os.makedirs(os.path.dirname(path) or ".", exist_ok=True)
    with open(path, "a") as f:
        f.write(json.dumps(entry) + "\n")


def merge(paths: list[str]) -> dict:
    """Results files of the same split, seed and episode count, side by side; a label given twice takes the
    later file's figures."""
    merged: dict = {}
    for path in paths:
        try:
            with open(path) as f:
                part = json.load(f)
        except json.JSONDecodeError as error:
            raise ValueError(f"--compare: {path} is not JSON ({error})") from error
        except OSError as error:
            raise ValueError(f"--compare: {path}: {error.strerror}") from error
        if not isinstance(part, dict) or not {"split", "seed", "episodes", "methods", "scenarios"} <= set(part):
            raise ValueError(f"--compare: {path} is not a results.json of python -m jaxplan.evaluate")
        if merged and (part["split"], part["seed"], part["episodes"]) != (merged["split"], merged["seed"],
                                                                          merged["episodes"]):
            raise ValueError(f"--compare: {path} used other episodes ({describe_split(part)}) than {paths[0]} "
                             f"({describe_split(merged)})")
        # Each method keeps the provenance of the look that measured it: a merge spans commits and dates.
        methods = {label: {**entry, "provenance": entry.get("provenance", part.get("provenance"))}
                   for label, entry in part["methods"].items()}
        merged = {**part, **merged, "methods": {**merged.get("methods", {}), **methods}}
        merged["scenarios"] = list(dict.fromkeys(merged["scenarios"] + part["scenarios"]))
    return merged
