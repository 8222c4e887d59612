"""`python -m studies.report`: the figures of the README, the docs and the studies, regenerated from the committed
results files.

Every block of the `DOCUMENTS` (README.md, the docs pages, the studies' READMEs) between `<!-- generated:NAME -->`
and `<!-- /generated:NAME -->` is `BLOCKS[NAME]` applied to the files in `SOURCES`; `python -m studies.report`
rewrites them and `--check` exits 1 when a document differs (studies/tests/test_readme.py runs the check), so no
figure can drift from its file.
"""

from __future__ import annotations

import csv
import dataclasses
import json
import os
import re
import sys
from collections.abc import Callable

import numpy as np

from jaxplan.agents.config import TrainConfig, json_tuples
from jaxplan.agents.presets import PRESETS
from jaxplan.cli.common import OneLineParser
from jaxplan.evaluation import comparison as paired_comparison
from jaxplan.evaluation.selection import chosen_seed, mean_over, seed_names
from jaxplan.provenance import REPO
from jaxplan.training.sweep import label as sweep_label

SOURCES = {
    "results": "docs/results.json",
    "tuning": "docs/planner_tuning.json",
    "runs": "docs/runs",
    "env": "benchmarks/results/env_throughput.json",
    "train": "benchmarks/results/train_throughput.json",
    "update": "benchmarks/results/update_throughput.json",
    "suite": "benchmarks/results/test_suite.json",
    "threshold": "benchmarks/results/time_to_threshold.json",
    "scaling": "benchmarks/results/scaling.json",
    "compat": "benchmarks/results/compat.json",
    "test_log": "docs/test_split_log.jsonl",
    "trackers": "docs/tracker_tuning.json",
    "sensing": "docs/sensing/results.json",
    "sensing_ensemble": "docs/sensing/ensemble/results.json",
    "sensing_tracks": "docs/sensing/tracks/results.json",
    "sensing_third": "docs/sensing/third/results.json",
    "sensing_third_confirm": "docs/sensing/third/confirm/results.json",
    "tracks_members": "docs/ablations/tracks_members",  # a folder: one member of the fine-tune alone in the trap
    "tracks_validation": "docs/ablations/tracks_training",  # a folder: one noise study at medium per candidate
    "sensing_cost": "benchmarks/results/sensing_cost.json",
    "first_run": "benchmarks/results/first_run.json",
    "kill_loop": "benchmarks/results/kill_loop.json",
    "profile": "benchmarks/results/learner_profile.json",
    "pqn_speed": "studies/learner_speed/pqn_speed.json",
    "env_speed": "studies/learner_speed/env_speed.json",
    "profile_baseline": "studies/learner_speed/learner_profile_4bb3db5.json",
    "onednn_prototype": "studies/learner_speed/onednn_prototype/result.json",
    "threshold_screen": "studies/learner_speed/threshold_screen.json",
    "threshold_ab": "studies/learner_speed/threshold_ab.json",
    "payoff_eval": "studies/learner_speed/payoff/eval.json",
    "payoff_results": "studies/learner_speed/payoff/results.json",
    "rerun_eval": "docs/runs/mixture-pqn-rerun/eval.json",
    "diagnosis": "studies/recipe/diagnosis.json",
    "recipe_planners": "studies/recipe/planners_validation/results.json",
    "recipe_sweeps": "studies/recipe/sweeps",  # a folder: one kept sweep per subfolder (keep_sweep)
    "recipe_checks": "studies/recipe",  # a folder: each check's run record in its own subfolder
    "final_look": "studies/final_look/look/results.json",
}
DOCUMENTS = ("README.md", "docs/environment.md", "docs/training.md", "docs/evaluation.md", "docs/sensing.md",
             "docs/compatibility.md", "docs/reliability.md", "docs/performance.md", "docs/update_speed.md",
             "docs/compute_per_step.md", "studies/planners/README.md", "studies/sensing/README.md",
             "studies/learner_speed/README.md", "studies/recipe/README.md")
BLOCK = re.compile(r"(<!-- generated:(?P<name>[\w-]+) -->\n)(?P<body>.*?)(<!-- /generated:(?P=name) -->)", re.S)
PLANNER_TEXT = {
    "reference_follower": "heads for the point 1 m ahead on the reference; no avoidance",
    "potential_field": "attraction to a look-ahead point on the reference, Khatib repulsion k(1/d - 1/d0)/d^2",
    "vortex_field": "the same plus the repulsion turned 90 degrees, which breaks head-on symmetry",
    "velocity_obstacle": "full responsibility: of the actions clear of every obstacle (at its current velocity) "
                         "for the horizon, the one closest to full speed toward the look-ahead point",
    "dynamic_window": "every action held for the horizon is scored on heading to the look-ahead point, clearance "
                      "over the horizon (capped at 1 m) and distance from the reference; the best admissible one",
}


def load_if_made(name: str):
    """`load(name)`, or None while the benchmark that writes it has not been run."""
    return load(name) if os.path.exists(os.path.join(REPO, SOURCES[name])) else None


def load(name: str, root: str = REPO):
    path = os.path.join(root, SOURCES[name])
    if name == "test_log":
        with open(path) as f:
            return [json.loads(line) for line in f if line.strip()]
    if name == "runs":
        runs = {}
        for run in sorted(os.listdir(path)):
            with open(os.path.join(path, run, "config.json")) as f, open(os.path.join(path, run, "eval.json")) as g:
                runs[run] = {"config": json.load(f), "eval": json.load(g)}
            with open(os.path.join(path, run, "metrics.csv")) as f:
                runs[run]["last"] = list(csv.DictReader(f))[-1]  # the run's final row (seed 0)
        return runs
    with open(path) as f:
        return json.load(f)


def _pct(rate: float) -> str:
    return f"{100 * rate:.1f}"


def _num(value: float, digits: int = 0) -> str:
    return f"{value:,.{digits}f}"


def where(record: dict) -> str:
    """One line naming the machine, versions, commit and date behind a results file."""
    p = record["provenance"]
    sha = (p["commit"] or "unknown")[:10] + (" with uncommitted changes" if p["dirty"] else "")
    return (f"{p['machine']['cpu']}, {p['machine']['cores']} cores, {', '.join(p['machine']['devices'])}; "
            f"jax {p['versions'].get('jax')}, Python {p['versions']['python']}; commit {sha}; {p['date'][:10]}")


def _table(header: list[str], rows: list[list[str]]) -> str:
    lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    return "\n".join(lines + ["| " + " | ".join(row) + " |" for row in rows])


def _looks(results: dict) -> str:
    """Where the figures were measured: one line, or one per look where `--compare` merged several."""
    looks: dict[str, list[str]] = {}
    for label, method in results["methods"].items():
        looks.setdefault(where(method) if "provenance" in method else where(results), []).append(label)
    if len(looks) == 1:
        return next(iter(looks))
    return "measured in " + "; ".join(f"{', '.join(labels)}: {line}" for line, labels in looks.items())


def comparison(results: dict) -> str:
    """Success % (collision %) and deviation / clearance per scenario and method."""
    methods, suite = results["methods"], results["scenarios"]
    cell = lambda m, s, fn: fn(methods[m]["scenarios"][s]) if s in methods[m]["scenarios"] else "-"  # noqa: E731
    success = [[s] + [cell(m, s, lambda r: f"{_pct(r['success_rate'])} ({_pct(r['collision_rate'])})")
                      for m in methods] for s in suite]
    deviation = [[s] + [cell(m, s, lambda r: f"{r['deviation_mean_m']:.2f} / {r['clearance_min_mean_m']:.2f}")
                        for m in methods] for s in suite]
    header = ["scenario", *methods]
    return "\n".join([
        f"The {results['split']} split (root seed {results['seed']}), {results['episodes']} episodes per scenario; "
        f"{_looks(results)}. Success % (collision %):", "", _table(header, success), "",
        "Mean deviation from the reference (m) / mean minimum clearance (m, edge to edge; negative: the episode "
        "ended in contact):", "", _table(header, deviation)])


def deterministic(results: dict) -> str:
    """The head-on grid, pass or fail per cell, a row per method and ball speed."""
    rows, delays = [], None
    for label, method in results["methods"].items():
        grid = method["head_on_grid"]
        delays = sorted({c["delay_s"] for c in grid})
        for speed in sorted({c["speed_m_s"] for c in grid}):
            cells = {c["delay_s"]: c for c in grid if c["speed_m_s"] == speed}
            rows.append([label, f"{speed:g}"] + [("pass" if cells[d]["outcome"] == "success" else cells[d]["outcome"])
                                                 for d in delays])
    passed = {label: sum(c["outcome"] == "success" for c in method["head_on_grid"])
              for label, method in results["methods"].items()}
    total = len(next(iter(results["methods"].values()))["head_on_grid"])
    summary = ", ".join(f"{label} {n}/{total}" for label, n in passed.items())
    return "\n".join([_table(["method", "ball m/s", *(f"delay {d:g} s" for d in delays)], rows), "",
                      f"Cells passed: {summary}."])


def _rate_line(r: dict) -> str:
    low, high = r["success_ci95"]
    return f"{_pct(r['success_rate'])}% [{_pct(low)}, {_pct(high)}]"


def _points(value: float) -> str:
    return f"{100 * value:+.1f}".replace("+0.0", "0.0").replace("-0.0", "0.0")


def versus(entry: dict, other: dict) -> paired_comparison.Difference:
    """One scenario's `entry` against `other` (summaries of the same episodes): paired where both hold the
    per-episode outcomes, unpaired from the counts where a record predates them."""
    return paired_comparison.compare(entry, other)


def worded(difference: paired_comparison.Difference) -> str:
    """The word and the difference in points with its 95% interval: "as good (-0.5 [-2.4, +1.3])"."""
    return (f"{difference.word} ({_points(difference.difference)} [{_points(difference.low)}, "
            f"{_points(difference.high)}]{'' if difference.paired else ', unpaired'})")


PAIRED_WORDS_RULE = ("**better** where the 95% interval of the difference in success (learned minus planner, in "
                     "points) lies above 0, **as good** where its lower end lies above -3 points, **behind** "
                     "otherwise; paired over the same episodes (Newcombe's square-and-add interval)")
WORDS_RULE = PAIRED_WORDS_RULE + ", or unpaired from the counts where a record predates per-episode outcomes"


def _pairing(flags) -> str:
    """How a block's comparisons were made, said once: paired, unpaired, or some of each."""
    flags = list(flags)
    if all(flags):
        return "every comparison paired over the same episodes"
    if not any(flags):
        return "every comparison unpaired (these records predate per-episode outcomes)"
    return "paired where both records keep per-episode outcomes, unpaired (from the counts) elsewhere"


def against_planners(methods: dict, learned: str, scenarios: list[str]) -> dict[str, tuple[str, str,
                                                                                           paired_comparison.Difference]]:
    """Per scenario, `learned` against every planner of `methods` (those with a planner source): the word, the
    planner and the difference of the strictest comparison (the lowest lower end)."""
    planners = [label for label, m in methods.items() if "planner" in m["source"]]
    out = {}
    for s in scenarios:
        name, difference = paired_comparison.strictest(methods[learned]["scenarios"][s],
                                                       {p: methods[p]["scenarios"][s] for p in planners})
        out[s] = (difference.word, name, difference)
    return out


def seed_against_planners(planners: dict, results: dict, scenarios: list[str]) -> dict:
    """One seed's `results` ({scenario: summary}) against every planner of a planners record (its "methods"),
    as `against_planners` words it."""
    return against_planners(dict(planners["methods"]) | {"mine": {"source": {}, "scenarios": results}}, "mine",
                            scenarios)


def bars(results: dict) -> str:
    """The comparison's bars, each with the figure reached and whether that meets it."""
    methods = results["methods"]
    learned = _learned(methods)
    planners = [m for m in methods if m not in learned]
    verdict = lambda ok: "**reached**" if ok else "**missed**"  # noqa: E731
    lines = []
    vo = methods.get("velocity_obstacle", {}).get("scenarios", {}).get("crossing")
    for label in learned:
        r = methods[label]["scenarios"].get("crossing")
        if r and vo:
            ratio = r["deviation_mean_m"] / vo["deviation_mean_m"]
            ok = r["success_rate"] >= 0.98 and ratio <= 1.5
            lines.append(f"- Crossing, at least 98% success with mean deviation at most 1.5x the velocity "
                         f"obstacle's, `{label}`: {verdict(ok)}: {_rate_line(r)}, deviation "
                         f"{r['deviation_mean_m']:.2f} m = {ratio:.2f}x the velocity obstacle's "
                         f"{vo['deviation_mean_m']:.2f} m.")
    field = methods.get("potential_field", {}).get("scenarios", {}).get("trap")
    if field:
        lines.append(f"- Trap, the plain potential field fails there: {verdict(field['success_rate'] == 0)}: it "
                     f"succeeds in {_pct(field['success_rate'])}% ({_pct(field['timeout_rate'])}% timeouts).")
    for label in learned:
        r = methods[label]["scenarios"].get("trap")
        if r:
            lines.append(f"- Trap, the learned policy succeeds in at least 90%, `{label}`: "
                         f"{verdict(r['success_rate'] >= 0.9)}: {_rate_line(r)}.")
    for label in learned:
        trained_on = methods[label]["source"].get("trained_on")
        judged = [s for s in methods[label]["scenarios"] if trained_on in ("mixture", s)]
        words = against_planners({p: methods[p] for p in planners} | {label: methods[label]}, label, judged)
        behind = [f"{s} ({worded(d)} against {p})" for s, (word, p, d) in words.items() if word == "behind"]
        lines.append(f"- `{label}` at least as good as every classical planner on every scenario it was trained "
                     f"for ({', '.join(judged)}; {WORDS_RULE}): {verdict(not behind)}"
                     + (f"; behind on {'; '.join(behind)}." if behind else "."))
    return "\n".join(lines)


HEADLINE = "mixture-pqn"  # the run folder of the one policy for every scenario (`make train-mixture-pqn`)
HEADLINE_FLOORS = {"circle_crossing": 0.95, "random": 0.95, "clutter": 0.95, "trap": 0.90}
HEADLINE_MINUTES = 60


def headline(results: dict, records: dict) -> str:
    """The headline's bars for the one policy for every scenario, each member of its three-seed run, on the test
    split: at least as good as the velocity obstacle everywhere (`WORDS_RULE`), floors on the hard scenes, deviation,
    wall clock."""
    methods, suite = results["methods"], results["scenarios"]
    members = sorted((label for label in _learned(methods)
                      if os.path.basename(os.path.normpath(methods[label]["source"]["run_dir"])) == HEADLINE),
                     key=lambda label: methods[label]["source"]["seed_index"])
    if not members or HEADLINE not in records or "velocity_obstacle" not in methods:
        return "Not yet evaluated (`make train-mixture-pqn`, then `make evaluate-mixture-pqn`)."
    vo = methods["velocity_obstacle"]["scenarios"]
    record = records[HEADLINE]
    chosen = chosen_seed(record["eval"])
    wall_min = record["eval"]["train_wall_s"] / 60
    rows = []
    for s in suite:
        rates = [methods[m]["scenarios"][s]["success_rate"] for m in members]
        rows.append([s] + [_rate_line(methods[m]["scenarios"][s]) for m in members]
                    + [f"{_pct(sum(rates) / len(rates))} ({_pct(min(rates))} to {_pct(max(rates))})",
                       _rate_line(vo[s])])
    rows.append(["mean deviation m"] + [f"{mean_over(methods[m]['scenarios'], 'deviation_mean_m'):.2f}"
                                        for m in members]
                + ["", f"{mean_over(vo, 'deviation_mean_m'):.2f}"])
    table = _table(["scenario", *(f"`{m}`" for m in members), "mean (lowest to highest)", "velocity_obstacle"],
                   rows)
    verdict = lambda ok: "**reached**" if ok else "**missed**"  # noqa: E731
    lines = [f"`{HEADLINE}` ({len(members)} seeds in one program, {wall_min:.1f} minutes of training on "
             f"{where(record['eval'])}) on the {results['split']} split, {results['episodes']} episodes per "
             f"scenario; success % [95% interval]:", "", table, "",
             f"The headline member, chosen on the validation split before this look (highest mean greedy success "
             f"in the run's own `eval.json`): seed {chosen}. The bars, for every member:"]
    for m in members:
        scenarios = methods[m]["scenarios"]
        words = {s: versus(r, vo[s]) for s, r in scenarios.items()}
        behind = [f"{s} {_rate_line(r)} against {_pct(vo[s]['success_rate'])}%, {worded(words[s])}"
                  for s, r in scenarios.items() if words[s].word == "behind"]
        short = [f"{s} {_pct(scenarios[s]['success_rate'])}% (floor {100 * floor:.0f}%)"
                 for s, floor in HEADLINE_FLOORS.items() if scenarios[s]["success_rate"] < floor]
        deviation, vo_deviation = mean_over(scenarios, "deviation_mean_m"), mean_over(vo, "deviation_mean_m")
        fast = wall_min <= HEADLINE_MINUTES
        ok = not behind and not short and deviation <= vo_deviation and fast
        mark = " (the headline member)" if methods[m]["source"]["seed_index"] == chosen else ""
        lines.append(f"- `{m}`{mark}: {verdict(ok)}. At least as good as the velocity obstacle on "
                     f"{len(scenarios) - len(behind)} of {len(scenarios)} scenarios"
                     + (f" (behind on {'; '.join(behind)})" if behind else "")
                     + "; floors (95% on circle_crossing, random and clutter, 90% on the trap) "
                     + (f"missed on {', '.join(short)}" if short else "met")
                     + f"; mean deviation {deviation:.2f} m against {vo_deviation:.2f} m "
                     + ("(no worse)" if deviation <= vo_deviation else "(worse)")
                     + f"; trained in {wall_min:.1f} of at most {HEADLINE_MINUTES} minutes.")
    return "\n".join(lines)


def decisions(results: dict) -> str:
    learned = _learned(results["methods"])
    rates = {label: [r["decisions_per_s"] for r in m["scenarios"].values()] for label, m in results["methods"].items()}
    planner = [v for label, values in rates.items() if label not in learned for v in values]
    policies = [v for label, values in rates.items() if label in learned for v in values]
    text = f"The planners decide {_num(min(planner))} to {_num(max(planner))} times per second on this CPU"
    if policies:
        text += f", the learned policies {_num(min(policies))} to {_num(max(policies))} (batch 500, rendering included)"
    return text + "."


def planners_table(tuning: dict) -> str:
    rows = [["`reference_follower`", PLANNER_TEXT["reference_follower"], "none"]]
    for name, record in tuning["planners"].items():
        values = ", ".join(f"{k.replace('_', ' ')} {v:g}" for k, v in record["chosen"].items())
        rows.append([f"`{name}`", PLANNER_TEXT[name], values])
    return _table(["planner", "what", "tuned parameters"], rows)


def tuning_edges(tuning: dict) -> str:
    """Which tuned values sit on an edge of their grid (where a wider grid might still move them)."""
    edges = []
    for name, record in tuning["planners"].items():
        for k, v in record["chosen"].items():
            values = sorted({point[k] for point in record["grid"]})
            if len(values) > 1 and v in (values[0], values[-1]):
                edges.append(f"{name}'s {k.replace('_', ' ')} ({v:g})")
    scores = ", ".join(f"{name} {_pct(r['chosen_mean_success'])}%" for name, r in tuning["planners"].items())
    text = (f"Tuned on {tuning['episodes_per_scenario']} validation episodes of each of the "
            f"{len(tuning['scenarios'])} suite scenarios; mean validation success of the choices: {scores}. ")
    return text + (f"On an edge of its grid: {', '.join(edges)}." if edges
                   else "No choice sits on an edge of its grid.")


def _override(value) -> str:
    """An env override as written: a number, or the channel tuple of an image's layout."""
    if isinstance(value, list | tuple):
        return "(" + ", ".join(_override(v) for v in value) + ")"
    return f"{value:g}" if isinstance(value, int | float) else str(value)


def _config_line(config: dict, updates: int) -> str:
    torso = (f"torso {tuple(config['conv_features'])} / {config['hidden']}"
             + (", LayerNorm" if config.get("layer_norm") else ""))
    if config.get("algorithm") == "pqn":
        line = (f"PQN, {config['num_envs']} environments x {config['rollout_steps']}-step rollouts, "
                f"{_num(config['total_env_steps'])} env steps, {_num(updates)} updates ({config['num_epochs']} "
                f"epoch(s) of {config['num_minibatches']} minibatches a rollout), Q(lambda {config['q_lambda']:g}) "
                f"targets, gamma {config['gamma']:g}, {config['loss']} loss, {config['optimizer']} at "
                f"{config['learning_rate']:g}, {torso}")
    else:
        line = (f"{config['num_envs']} environments, {_num(config['total_env_steps'])} env steps, {_num(updates)} "
                f"updates (one per {config['env_steps_per_update']} env steps after the first "
                f"{_num(config['learning_starts'])}), batch {config['batch_size']}, replay "
                f"{_num(config['buffer_size'])}, gamma {config['gamma']:g}, {config['n_step']}-step "
                f"{'double ' if config['double_dqn'] else ''}DQN targets, {config['loss']} loss, {config['optimizer']} "
                f"at {config['learning_rate']:g}")
    overrides = config.get("env_overrides") or []
    if overrides:
        line += "; env params " + ", ".join(f"{name} {_override(value)}" for name, value in overrides)
    return line


def runs(records: dict) -> str:
    """Each committed training run: its config, wall time and its own validation check."""
    blocks = []
    for name, record in records.items():
        config, evaluation = record["config"], record["eval"]
        updates = int(record["last"]["updates"])
        header = (f"- `{name}` (`{config['env']}`): {_config_line(config, updates)}; "
                  f"**{_num(evaluation['train_wall_s'])} s** "
                  f"of training on {where(evaluation)}. Its greedy policy on the validation split "
                  f"({evaluation['split']} root {evaluation['seed']}"
                  + (", with the run's env params" if config.get("env_overrides") else "") + "):")
        seeds = seed_names(evaluation)
        if len(seeds) == 1:
            rows = [[scenario, str(r["episodes"]), _rate_line(r), _pct(r["collision_rate"]), _pct(r["timeout_rate"]),
                     f"{r['deviation_mean_m']:.3f}"] for scenario, r in evaluation["seed_0"].items()]
            table = _table(["scenario", "episodes", "success [95% CI]", "collision %", "timeout %",
                            "mean deviation m"], rows)
        else:  # a member per column: success [interval] (mean deviation m)
            rows = [[scenario, str(r["episodes"])] + [
                f"{_rate_line(evaluation[seed][scenario])} ({evaluation[seed][scenario]['deviation_mean_m']:.2f})"
                for seed in seeds] for scenario, r in evaluation["seed_0"].items()]
            rows.append(["mean", ""] + [f"{_pct(mean_over(evaluation[seed], 'success_rate'))}% "
                                        f"({mean_over(evaluation[seed], 'deviation_mean_m'):.2f})" for seed in seeds])
            table = _table(["scenario", "episodes", *(f"seed {seed[5:]}: success [95% CI] (mean deviation m)"
                                                      for seed in seeds)], rows)
        blocks.append(header + "\n\n" + table)
    return "\n\n".join(blocks)


def env_throughput(results: dict) -> str:
    # Records before `Environment.step_batch` timed vmap(env.step) alone, in the JAX column.
    rows = [[str(r["obstacles"]), str(r["num_envs"]), _num(r["jax_steps_per_s"]),
             _num(r["jax_vmap_step_steps_per_s"]) if "jax_vmap_step_steps_per_s" in r else "-",
             _num(r["numpy_steps_per_s"]), f"{r['speedup_vs_numpy']:.1f}x", f"{100 * r['jax_sensor_share']:.0f}%",
             f"{100 * r['numpy_sensor_share']:.0f}%", f"{100 * r['fraction_of_write_bound']:.1f}%",
             f"{r['jax_compile_s']:.1f}"] for r in results["rows"]]
    header = ["obstacles", "envs", "JAX steps/s", "JAX vmap(step) steps/s", "NumPy steps/s", "ratio",
              "JAX sensor share", "NumPy sensor share", "% of write bound", "compile s"]
    return (f"`{results['command']}`, {results['statistic']} of {results['repeats']} timed runs per side; "
            f"{where(results)}. Write bound: filling a 512 MB buffer at "
            f"{results['write_bandwidth_bytes_per_s'] / 1e9:.2f} GB/s, "
            f"{_num(results['write_bandwidth_bytes_per_s'] / results['observation_bytes'])} observations/s.\n\n"
            + _table(header, rows))


PROFILE_PHASES = ("env_dynamics", "sensor", "acting_forward", "bootstrap", "sampling_gathering", "forward_backward",
                  "optimiser")


def learner_profile(record: dict | None, source: str = "profile") -> str:
    """Each learner's share of time per phase, from `benchmarks/learner_profile.py`'s record."""
    if record is None:
        return "Not yet run (`python benchmarks/learner_profile.py` writes the record)."

    def cell(row: dict, name: str) -> str:
        phase = row["phases"].get(name)
        if phase is None:
            return "-"
        rate = f" ({phase['gflops_per_s']:.0f} GFLOP/s)" if "gflops_per_s" in phase else ""
        return f"{100 * phase['share']:.0f}%{rate}"

    rows = [[r["algorithm"], r["torso"], r["env"], _num(r["env_steps_per_s"]), f"{r['learner_gflops_per_s']:.0f}",
             *(cell(r, name) for name in PROFILE_PHASES), f"{r['phases_sum_over_whole']:.2f}"]
            for r in record["rows"]]
    header = ["learner", "torso", "env", "env steps/s", "GFLOP/s", *(n.replace("_", " ") for n in PROFILE_PHASES),
              "sum / whole"]
    return (f"`{record['command']}`, {record['statistic']} of {record['repeats']} timed runs of each phase's own "
            f"program and of the whole; {where(record)}. Shares are of the whole learner's time per env step; "
            "\"sum / whole\" checks the phases against it (`" + SOURCES[source] + "`).\n\n" + _table(header, rows))


def pqn_speed(record: dict | None) -> str:
    """PQN's env steps/s here against the baseline checkout, from `studies/learner_speed/pqn_speed_ab.py`."""
    if record is None:
        return "Not yet run (`python studies/learner_speed/pqn_speed_ab.py --baseline DIR` writes the record)."
    base = record["baseline_commit"][:7]
    rows = [[f"`{r['preset']}`", _num(r["baseline_env_steps_per_s"]), _num(r["env_steps_per_s"]), f"{r['ratio']:.2f}x"]
            for r in record["rows"]]
    return (f"Env steps/s of the whole learner, {record['statistic']} over {record['rounds']} alternating rounds of "
            f"a fresh process per checkout; {where(record)}; baseline {base} (`{SOURCES['pqn_speed']}`).\n\n"
            + _table(["preset", f"{base} env steps/s", "this commit", "ratio"], rows))


def env_speed(record: dict | None) -> str:
    """The world's batched steps/s here against the baseline checkout, from `studies/learner_speed/env_speed_ab.py`."""
    if record is None:
        return "Not yet run (`python studies/learner_speed/env_speed_ab.py --baseline DIR` writes the record)."
    base = record["baseline_commit"][:7]
    rows = [[str(r["obstacles"]), str(r["num_envs"]), _num(r["baseline_steps_per_s"]), _num(r["steps_per_s"]),
             f"{r['ratio']:.2f}x"] for r in record["rows"]]
    frames = "the same" if record["frames_equal"] else "NOT the same"
    return (f"Env steps/s of the batched step (scenario `random`), {record['statistic']} over {record['rounds']} "
            f"alternating rounds of a fresh process per checkout; {where(record)}; baseline {base} "
            f"(`{SOURCES['env_speed']}`). Frames of a 60-step rollout of 64 envs with many episode ends on "
            f"{', '.join(record['frames_sha256']['this'][0])}: {frames} on both checkouts (SHA-256).\n\n"
            + _table(["obstacles", "envs", f"{base} steps/s", "this commit", "ratio"], rows))


def _seconds(value: float | None) -> str:
    return "not reached" if value is None else f"{value:.1f}"


def threshold_screen(record: dict | None) -> str:
    """The pqn-preset variants' time to threshold, compile included, from `threshold_ab.py screen`."""
    if record is None:
        return "Not yet run (`python studies/learner_speed/threshold_ab.py screen` writes the record)."
    rows = []
    for r in record["rows"]:
        seeds = r["run"]["seeds"]
        steps = " / ".join("-" if s["env_steps_to_threshold"] is None else _num(s["env_steps_to_threshold"])
                           for s in seeds)
        each = " / ".join(_seconds(s["seconds_to_threshold"]) for s in seeds)
        overrides = ", ".join(f"{k}={v}" for k, v in r["overrides"].items()) or "(the preset)"
        rows.append([f"`{r['candidate']}`", overrides, f"{r['setup_s']:.1f}", steps, each,
                     _seconds(r["seconds_to_threshold"])])
    return (f"Seconds to {100 * record['threshold']:.0f}% greedy success on crossing's {record['episodes']} validation "
            f"episodes, setup (trainer, init and first chunk compiled) included, seeds "
            f"{', '.join(map(str, record['seeds']))} each; {where(record)} (`{SOURCES['threshold_screen']}`). "
            f"Chosen by the rule in `threshold_ab.py`: `{record['chosen']}`.\n\n"
            + _table(["setting", "overrides of `pqn`", "setup s", "env steps to threshold, per seed",
                      "seconds per seed", "median s"], rows))


def threshold_ab(record: dict | None) -> str:
    """This checkout against the baseline's preset on fresh seeds, cold and warm, from `threshold_ab.py confirm`."""
    if record is None:
        return "Not yet run (`python studies/learner_speed/threshold_ab.py confirm ...` writes the record)."
    base = record["baseline_commit"][:7]
    mine = f"this commit, `{record['candidate']}`" if record["candidate"] != "preset" else "this commit, `pqn`"
    sides = (("baseline", f"{base}, `pqn`", "cold"), ("this", mine, "cold"),
             ("baseline_warm", f"{base}, `pqn`", "warm: JAX's persistent compilation cache"),
             ("this_warm", mine, "warm: jaxplan's program cache"))
    rows = []
    for side, label, compiled in sides:
        r = record[side]
        rows.append([label, compiled, f"{r['setup_s']:.1f}", _seconds(r["train_s_to_threshold"]),
                     _seconds(r["seconds_to_threshold"]),
                     "-" if r["env_steps_to_threshold"] is None else _num(r["env_steps_to_threshold"])])

    def ratio(value: float | None) -> str:
        return "not measured (a side missed the threshold)" if value is None else f"{value:.2f}x"

    return (f"Seconds to {100 * record['threshold']:.0f}% greedy success on crossing's {record['episodes']} validation "
            f"episodes, {record['statistic']} (seeds {', '.join(map(str, record['seeds']))}, {record['rounds']} "
            f"alternating rounds of a fresh process per checkout and cache); {where(record)} "
            f"(`{SOURCES['threshold_ab']}`). Time to threshold, setup included, against the baseline's: "
            f"{ratio(record['speedup'])} cold, {ratio(record['speedup_warm'])} warm (a second run of the config, its "
            "programs compiled by a first).\n\n"
            + _table(["learner", "compiled programs", "setup s", "training s", "total s", "env steps"], rows))


def payoff(mine: dict | None, paired: dict | None, rerun: dict) -> str:
    """The mixture-pqn recipe trained longer against its rerun, per seed and scenario, and against the
    velocity obstacle on the same validation episodes, from `make payoff`'s records."""
    if mine is None or paired is None:
        return "Not yet run (`make payoff` in studies/learner_speed writes the records)."
    seeds = sorted(k for k in mine if k.startswith("seed_"))
    scenarios = list(mine[seeds[0]])
    rows = [[s, " / ".join(_pct(rerun[k][s]["success_rate"]) for k in seeds),
             " / ".join(_pct(mine[k][s]["success_rate"]) for k in seeds)] for s in scenarios]
    table = _table(["scenario", "rerun (491,520 env steps), seeds 0 / 1 / 2", "payoff run, seeds 0 / 1 / 2"], rows)
    methods = paired["methods"]
    members = [label for label in methods if "planner" not in methods[label]["source"]]
    vo = methods["velocity_obstacle"]["scenarios"]
    lines = []
    for s in paired["scenarios"]:
        low, high = vo[s]["success_ci95"]
        cells = [methods[m]["scenarios"][s] for m in members]
        each = ", ".join(f"{_pct(c['success_rate'])} ({_pct(c['success_ci95'][0])} to {_pct(c['success_ci95'][1])})"
                         for c in cells)
        words = ", ".join(worded(versus(c, vo[s])) for c in cells)
        lines.append(f"- {s}: the velocity obstacle {_pct(vo[s]['success_rate'])} ({_pct(low)} to {_pct(high)}); "
                     f"the payoff run's members {each}; against the velocity obstacle: {words}")
    return (f"Greedy success on {mine[seeds[0]][scenarios[0]]['episodes']} validation episodes per scenario "
            f"(the runs' end-of-run checks; `{SOURCES['payoff_eval']}`, {where(mine)}, "
            f"{mine['train_wall_s'] / 60:.0f} minutes of training; the rerun "
            f"`{SOURCES['rerun_eval']}`).\n\n" + table + "\n\nOn the same validation episodes, with 95% Wilson "
            f"intervals (`{SOURCES['payoff_results']}`, {paired['episodes']} episodes each):\n\n" + "\n".join(lines))


def speed_bound(profile: dict | None, speed: dict | None, update: dict) -> str:
    """How far PQN's env steps/s can go with the Q-network's passes as they are, and what the 3x bar asks of
    them, from the profile (shares), the whole-learner A/B (today's ratio) and `make bench-update`."""
    if profile is None or speed is None:
        return "Not yet run (the profile and `pqn_speed_ab.py` write the records)."
    row = next(r for r in profile["rows"] if (r["algorithm"], r["torso"], r["env"]) == ("pqn", "small", "crossing"))
    shares = {name: phase["share"] for name, phase in row["phases"].items()}
    total = sum(shares.values())
    act, train = shares["acting_forward"] / total, shares["forward_backward"] / total
    rest = 1.0 - act - train
    today = next(r["ratio"] for r in speed["rows"] if r["preset"] == "pqn")
    needed = (act + train) / (today / 3.0 - rest) if today / 3.0 > rest else float("inf")
    text = (f"PQN's small torso on crossing spends {100 * (act + train):.0f}% of an env step in the Q-network's passes "
            f"(acting forward {100 * act:.0f}%, training forward and backward {100 * train:.0f}%; "
            f"`{SOURCES['profile']}`, {where(profile)}), and runs at {today:.2f}x the baseline's env steps/s "
            f"(`{SOURCES['pqn_speed']}`). With every other phase free it would reach {today / (act + train):.2f}x; "
            f"3x asks the two passes to run {needed:.1f}x as fast as they do now.")
    if update["provenance"]["machine"]["cpu"] != profile["provenance"]["machine"]["cpu"]:
        return text + (f" `make bench-update`'s record was measured on another machine ({where(update)}): no PyTorch "
                       "rate to set beside it here.")

    def best(framework: str, kind: str, batch: int) -> float:
        return max(r["samples_per_s"] for r in update["rows"] if r["framework"] == framework and r["pass"] == kind
                   and r["batch"] == batch and r["dtype"] == "float32")

    act_batch = min(b for b in {r["batch"] for r in update["rows"] if r["pass"] == "act"} if b >= 32)
    f_train, f_act = best("torch", "train", 32) / best("jax", "train", 32), \
        best("torch", "act", act_batch) / best("jax", "act", act_batch)
    at_torch = today / (rest + train / f_train + act / f_act)
    return text + (f" On the same machine (`{SOURCES['update']}`, {where(update)}) PyTorch float32 runs the Nature "
                   f"torso's training pass at batch 32 {f_train:.2f}x and its forward at batch {act_batch} "
                   f"{f_act:.2f}x as fast as the best JAX path; the learner's passes at those ratios would put it "
                   f"at {at_torch:.2f}x the baseline.")


def onednn_prototype(record: dict | None) -> str:
    """The oneDNN prototype against the patches path, from its `compare.py` record."""
    if record is None:
        return "Not yet run (`python studies/learner_speed/onednn_prototype/compare.py` writes the record)."
    rows = {(r["impl"], r["batch"]): r for r in record["rows"]}
    table = []
    for batch in sorted({b for _, b in rows}):
        for kind in ("train", "act"):
            ours, theirs = (rows[(impl, batch)][f"{kind}_samples_per_s"] for impl in ("patches", "onednn"))
            table.append([str(batch), _num(ours), _num(theirs), f"{theirs / ours:.2f}x", kind])
    worst = max(max(layer["output"], layer["input_gradient"]) for layer in record["layers"])
    return (f"Samples/s of the small torso with LayerNorm, {record['statistic']} of {record['repeats']} timed calls; "
            f"{where(record)}. Each prototype conv equals `lax.conv` to {worst:.0e} (outputs and input gradients) "
            f"on the torso's three shapes (`{SOURCES['onednn_prototype']}`).\n\n"
            + _table(["batch", "patches", "oneDNN prototype", "ratio", "pass"], table))


def train_throughput(results: dict) -> str:
    if not 0 < results["fraction_of_roofline"] <= 1:  # a loop faster than its own products is a broken measurement
        raise ValueError(f"{SOURCES['train']}: the fused loop at {results['fraction_of_roofline']:.0%} of its "
                         "roofline; re-run make bench-train")
    rows = []
    for name, row in results["settings"].items():
        fused, unfused = row["fused"], row["unfused"]
        rows.append([name, _num(fused["env_steps_per_s"]), f"{fused['updates_per_s']:.1f}",
                     _num(unfused["env_steps_per_s"]), f"{row['fused_over_unfused']:.2f}x",
                     f"{fused['compile_s']:.1f} s"])
    torch = results.get("torch")
    if torch:
        rows.append([f"PyTorch {torch['version']} SB3-style, 1 env, {torch['threads']} threads",
                     _num(torch["env_steps_per_s"]), f"{torch['updates_per_s']:.1f}", "",
                     f"fused JAX: {results['fused_over_torch']:.2f}x", ""])
    table = _table(["setting", "fused env steps/s", "updates/s", "non-fused env steps/s", "fused / non-fused",
                    "compile"], rows)
    flops = (f"One update (forward and backward on 32 frames, target forward) is "
             f"{results['update_flops'] / 1e9:.2f} GFLOP counted from the layer shapes "
             f"({results['xla_update_flops'] / 1e9:.2f} by XLA's cost analysis) and takes "
             f"{1e3 * results['update_seconds']:.1f} ms: "
             f"{results['update_flops'] / results['update_seconds'] / 1e9:.0f} GFLOP/s against a float32 matmul "
             f"rate of {results['matmul_flops_per_s'] / 1e9:.0f} GFLOP/s (2048^3). "
             f"At the paper's settings an env step costs {results['flops_per_env_step'] / 1e9:.3f} GFLOP: a roofline "
             f"of {_num(results['roofline_env_steps_per_s'])} env steps/s, of which the fused loop reaches "
             f"{100 * results['fraction_of_roofline']:.0f}%.")
    return (f"`{results['command']}`, {results['statistic']} of {results['repeats']} timed runs per side; "
            f"{where(results)}.\n\n{table}\n\n{flops}")


def update_throughput(results: dict) -> str:
    """Samples/s of each implementation per pass and batch, side by side, with GFLOP/s."""
    columns = sorted({(r["framework"], r["impl"], r["dtype"]) for r in results["rows"]},
                     key=lambda c: (c[0] != "jax", c))
    rows = []
    for kind in ("train", "act"):
        for batch in sorted({r["batch"] for r in results["rows"] if r["pass"] == kind}):
            cells = {(r["framework"], r["impl"], r["dtype"]): r for r in results["rows"]
                     if r["pass"] == kind and r["batch"] == batch}
            rows.append([kind, str(batch)] + [f"{_num(cells[c]['samples_per_s'])} ({cells[c]['gflop_per_s']:.0f})"
                                              if c in cells else "-" for c in columns])
    header = ["pass", "batch", *(f"{f} {i} {d}" for f, i, d in columns)]
    rates = results["matmul_gflop_per_s"]
    return (f"`{results['command']}`, {results['statistic']} of {results['repeats']} timed calls; {where(results)}. "
            f"Samples/s (achieved GFLOP/s); 2048^3 matmul: {rates['float32']:.0f} GFLOP/s float32, "
            f"{rates['bfloat16']:.0f} bfloat16.\n\n" + _table(header, rows))


def _speed(results: dict, framework: str, impl: str, dtype: str, kind: str, batch: int) -> float | None:
    for r in results["rows"]:
        if (r["framework"], r["impl"], r["dtype"], r["pass"], r["batch"]) == (framework, impl, dtype, kind, batch):
            return r["samples_per_s"]
    return None


UPDATE_CHANGES = (  # (what changed, from (impl, dtype), to (impl, dtype)), all JAX
    ("space-to-depth first layer (`strided` -> `patches`)", ("strided", "float32"), ("patches", "float32")),
    ("bfloat16 compute, float32 accumulation (`patches`)", ("patches", "float32"), ("patches", "bfloat16")),
    ("XLA's own convolution instead of patches (float32)", ("patches", "float32"), ("xla", "float32")),
    ("XLA's own convolution, bfloat16", ("xla", "float32"), ("xla", "bfloat16")),
)


def update_changes(results: dict) -> str:
    """What each change to the update bought: the ratio of samples/s, per pass and batch, from one run."""
    cells = sorted({(r["pass"], r["batch"]) for r in results["rows"]}, key=lambda c: (c[0] != "train", c[1]))
    rows = []
    for label, before, after in UPDATE_CHANGES:
        ratios = []
        for kind, batch in cells:
            old, new = _speed(results, "jax", *before, kind, batch), _speed(results, "jax", *after, kind, batch)
            ratios.append(f"{new / old:.2f}x" if old and new else "-")
        rows.append([label, *ratios])
    header = ["change", *(f"{kind} {batch}" for kind, batch in cells)]
    return f"From `{SOURCES['update']}` ({where(results)}).\n\n" + _table(header, rows)


def update_bars(results: dict, train: dict | None = None) -> str:
    """Issue 33's bar for the update, every pass and batch against the strongest PyTorch configuration in the
    same run (float32 where this CPU emulates bfloat16), with the best JAX variant; and the whole training loop
    against the SB3-style PyTorch DQN (`make bench-train`)."""
    def best(framework: str, kind: str, batch: int) -> tuple[float, str] | None:
        options = [(r["samples_per_s"], f"{r['impl']} {r['dtype']}" if framework == "jax" else r["dtype"])
                   for r in results["rows"]
                   if r["framework"] == framework and r["pass"] == kind and r["batch"] == batch]
        return max(options) if options else None

    rows = []
    for kind in ("train", "act"):
        for batch in sorted({r["batch"] for r in results["rows"] if r["pass"] == kind}):
            torch, mine = best("torch", kind, batch), best("jax", kind, batch)
            if torch is None or mine is None:
                continue
            rows.append([f"{kind}, batch {batch}: at least PyTorch's best ({torch[1]})", _num(torch[0]),
                         f"{_num(mine[0])} ({mine[1]}, {mine[0] / torch[0]:.2f}x)",
                         "reached" if mine[0] >= torch[0] else "missed"])
    if train and train.get("torch"):
        torch_steps = train["torch"]["env_steps_per_s"]
        ratio = train["fused_over_torch"]
        rows.append(["`make bench-train`, paper setting: at least 3x the SB3-style PyTorch DQN (env steps/s)",
                     _num(3 * torch_steps), f"{_num(ratio * torch_steps)} (fused, {ratio:.2f}x)",
                     "reached" if ratio >= 3 else "missed"])
    return _table(["bar", "needed (samples/s)", "best JAX", ""], rows)


def threshold(record: dict | None) -> str:
    """Time to a greedy validation success rate per learner and torso, and the issue's two PQN bars."""
    if record is None:
        return "Not yet measured (`make bench-threshold` writes the record)."
    def is_preset(row: dict) -> bool:
        """Whether the row trained its preset as the code has it now (the checking cadence aside)."""
        cadence = {"log_every", "checkpoint_every", "eval_episodes"}
        now = dataclasses.asdict(TrainConfig(**PRESETS[row["preset"]]))
        # A field missing from the record was added after it, and every field's default keeps the behaviour the
        # trainer had before it existed: a missing field counts as its default.
        defaults = dataclasses.asdict(TrainConfig())
        then = {k: json_tuples(v) for k, v in row["config"].items()}
        return all(then.get(k, defaults[k]) == v for k, v in now.items() if k not in cadence)

    table = []
    for r in record["rows"]:
        steps, seconds = r["env_steps_to_threshold"], r["seconds_to_threshold"]
        bare = r.get("seconds_to_threshold_no_compile")
        each = ", ".join(_num(x["seconds_to_threshold"], 1) if x["reached"] else "not reached" for x in r["seeds"])
        table.append([r["learner"] + (" (preset)" if is_preset(r) and r["framework"] == "jax" else ""), r["framework"]
                      + (f" {r['torch']}" if r.get("torch") else ""), r["torso"],
                      _num(r["flops_per_env_step"] / 1e6, 1), _num(steps) if steps else "not reached",
                      _num(seconds, 1) if seconds else "not reached", _num(bare, 1) if bare else "not reached",
                      _num(r["compile_s"], 1), each,
                      _num(r["success_per_minute"], 2) if r["success_per_minute"] else "n/a"])
    lines = [f"From `{SOURCES['threshold']}` ({where(record)}); `{record['command']}`. Greedy success of at "
             f"least {_pct(record['threshold'])}% on {record['episodes']} validation episodes of {record['env']}, "
             f"checked every 4,000-5,120 env steps (outside the timing); medians over "
             f"{len(record['rows'][0]['seeds'])} seed(s) per learner, trained one after another. Every row trained "
             "the task, none is an estimate; each counts every env step, the learning-start steps included, and "
             "its setup (JAX: init and compile; PyTorch: envs, the adapter's compile, the network) once per seed. "
             "Success per minute is the success rate at the threshold over the minutes to it, setup included.", "",
             _table(["learner", "framework", "torso", "MFLOP per env step", "env steps to threshold",
                     "s to threshold (setup included)", "s without setup", "setup s", "each seed's s (setup included)",
                     "success per minute"], table)]

    def preset_row(algorithm: str, framework: str) -> dict | None:
        rows = [r for r in record["rows"] if r["algorithm"] == algorithm and r["framework"] == framework
                and is_preset(r)]
        return rows[0] if rows else None

    pqn = preset_row("pqn", "jax")
    bars = []
    for name, algorithm, framework, need in (("the DQN default", "dqn", "jax", 3),
                                             ("Stable-Baselines3's DQN", "dqn", "torch", 5),
                                             ("the PyTorch PQN", "pqn", "torch", None)):
        other = preset_row(algorithm, framework)
        what = f"at least {need}x faster than {name}" if need else f"against {name}"
        if other and pqn and other["seconds_to_threshold"] and pqn["seconds_to_threshold"]:
            whole = other["seconds_to_threshold"] / pqn["seconds_to_threshold"]
            bare = other["seconds_to_threshold_no_compile"] / pqn["seconds_to_threshold_no_compile"]
            verdict = ("" if need is None else ", reached" if whole >= need else ", missed")
            bars.append(f"- The PQN preset {what}: {whole:.1f}x with setup included{verdict} "
                        f"({bare:.1f}x without).")
        else:
            bars.append(f"- The PQN preset {what}: not measured (no row trains the preset as the code has it now, "
                        "or a row did not reach the threshold on every seed).")
    return "\n".join(lines + [""] + bars)


def torso_table(record: dict | None) -> str:
    """The time-to-threshold rows side by side by torso: the measurement behind the choice."""
    if record is None:
        return "Not yet measured (`make bench-threshold` writes the record)."
    table = [[r["learner"], r["torso"], _num(r["flops_per_env_step"] / 1e6, 1),
              _num(r["env_steps_to_threshold"]) if r["env_steps_to_threshold"] else "not reached",
              _num(r["seconds_to_threshold"], 1) if r["seconds_to_threshold"] else "not reached",
              _num(r["seconds_to_threshold_no_compile"], 1) if r["seconds_to_threshold_no_compile"] else "not reached",
              ", ".join(_num(x["seconds_to_threshold"], 1) if x["reached"] else "-" for x in r["seeds"])]
             for r in record["rows"] if r["framework"] == "jax"]
    return "\n".join([f"From `{SOURCES['threshold']}` ({where(record)}); `{record['command']}`: seconds "
                      f"to {_pct(record['threshold'])}% greedy success on {record['episodes']} validation episodes "
                      "of crossing, median over seeds, with and without init and compile.", "",
                      _table(["learner", "torso", "MFLOP per env step", "env steps to threshold",
                              "s to threshold", "s without compile", "each seed's s"], table)])


def torso_choice(record: dict | None) -> str:
    """Per learner, the torso that reached the threshold soonest (median over seeds), and the preset's."""
    if record is None:
        return "Not yet measured (`make bench-threshold` writes the record)."
    lines = []
    for algorithm in ("dqn", "pqn"):
        rows = [r for r in record["rows"] if r["algorithm"] == algorithm and r["framework"] == "jax"]
        reached = sorted((r for r in rows if r["seconds_to_threshold"]), key=lambda r: r["seconds_to_threshold"])
        preset = PRESETS[rows[0]["preset"]] if rows else {}
        preset_torso = (tuple(preset.get("conv_features", TrainConfig.conv_features)),
                        preset.get("hidden", TrainConfig.hidden))
        uses = [r for r in rows if (tuple(r["config"]["conv_features"]), r["config"]["hidden"]) == preset_torso]
        if not reached:
            lines.append(f"- {algorithm}: no torso reached the threshold.")
            continue
        best = reached[0]
        others = ", ".join(f"{r['torso']} {_num(r['seconds_to_threshold'], 1)} s" for r in reached[1:]) or "none"
        seconds = _num(best["seconds_to_threshold"], 1)
        lines.append(f"- {algorithm}: soonest with the {best['torso']} torso, {seconds} s "
                     f"(others: {others}); the `{rows[0]['preset']}` preset uses "
                     f"{uses[0]['torso'] if uses else 'another torso'}.")
    return "\n".join(lines)


def scaling(record: dict | None) -> str:
    """Throughput against the number of devices the envs are split over."""
    if record is None:
        return "Not yet measured (`make bench-scaling` writes the record)."
    base = {r["learner"]: r["env_steps_per_s"] for r in record["rows"] if r["devices"] == 1}
    table = [[r["learner"], str(r["devices"]), _num(r["env_steps_per_s"]), _num(r["updates_per_s"], 1),
              f"{r['env_steps_per_s'] / base[r['learner']]:.2f}x" if r["learner"] in base else "n/a",
              _num(r["compile_s"], 1)] for r in record["rows"]]
    return "\n".join([f"From `{SOURCES['scaling']}` ({where(record)}); `{record['command']}`; devices: "
                      f"{record['device_kind']} ({record['platform']}). Median of {record['repeats']} chunks of "
                      f"the same global config per row.", "",
                      _table(["learner", "devices", "env steps/s", "updates/s", "vs 1 device", "compile s"], table)])


def compat(record: dict | None) -> str:
    """Short training runs through each adapter (benchmarks/compat_runs.py)."""
    if record is None:
        return "Not yet measured (`make bench-compat` writes the record)."
    table = [[r["path"], r["learner"], r["env"], f"{r['env_steps']:,}", _num(r["wall_s"], 1),
              f"{r['metric']}: {r['value']} ({r['interval95'][0]} to {r['interval95'][1]}), {r['episodes']} episodes"]
             for r in record["rows"]]
    return "\n".join([f"From `{SOURCES['compat']}` ({where(record)}); `{record['command']}`. One seed a row; wall "
                      "time from the start of training, compile included.", "",
                      _table(["path", "learner", "env", "env steps", "wall s", "result (95% interval)"], table)])


def tests(suite: dict | None) -> str:
    if suite is None:  # the record is made from a fresh clone of a commit that must already pass without it
        return "Not yet timed from a fresh clone (`make bench-suite` writes the record)."
    return (f"`{suite['command']}` from a fresh clone: {suite['passed']} tests passed in "
            f"{suite['seconds'] / 60:.1f} min ({where(suite)}).")


def test_reads(entries: list[dict]) -> dict[int, dict]:
    """Per test root in the log's order: its reads (looks that started, stopped ones included) and whether a later
    line retired it; a root's reads are the lines that name it and are neither notes nor retirements."""
    roots: dict[int, dict] = {}
    for e in entries:
        if "note_on" in e:
            continue
        root = roots.setdefault(e["test_seed"], {"reads": [], "retired": None})
        if e.get("retired"):
            root["retired"] = e
        else:
            root["reads"].append(e)
    return roots


def logged_labels(entry: dict) -> list[str]:
    """The policies a log line names: an evaluation's and a noise study's as sources ({"label": ...}), the sealed
    look's learned policies so and its planners by their names."""
    return [p if isinstance(p, str) else p["label"] for p in entry.get("policies", [])]


def test_log(entries: list[dict]) -> str:
    """Every read of each test root, counted from the log, with the notes on each (lines `{"note_on": date, "note":
    ...}` or `{"note_on": date, "read_and_after": ...}`: what the read was and which design steps followed it)."""
    notes: dict[str, list[str]] = {}
    for e in entries:
        if "note_on" in e:
            notes.setdefault(e["note_on"], []).append(
                e["note"] if "note" in e else f"This read: {e['read_and_after']}")
    lines = [f"From `{SOURCES['test_log']}`, every line of which a look writes before it plays:"]
    for seed, root in test_reads(entries).items():
        status = f"{root['retired']['note']} ({root['retired']['date']})" if root["retired"] else "in use"
        count = f"**{len(root['reads'])} read(s)** on record" + (" (its reads predate the log)" if not root["reads"]
                                                               else "")
        lines.append(f"- Test root {seed}: {count}; {status}")
        for e in root["reads"]:
            labels = ", ".join(logged_labels(e))
            note = "".join(f" {n}" for n in notes.get(e["date"], []))
            lines.append(f"  - {e['date'][:16].replace('T', ' ')} UTC, commit {(e['commit'] or 'unknown')[:10]}"
                         f"{' with uncommitted changes' if e['dirty'] else ''}: {labels} on {len(e['scenarios'])} "
                         f"scenario(s), {e['episodes']} episodes each.{note}")
    return "\n".join(lines)


def trackers_table(record: dict | None) -> str:
    """The tracker gains chosen per planner and sensing level, with their mean validation success."""
    if record is None:
        return "Not yet tuned (`python -m studies.sensing.tune_trackers` writes the record)."
    levels = list(record["levels"])
    points = 1
    for values in record["grid"].values():
        points *= len(values)
    rows = []
    for name, by_level in record["planners"].items():
        rows.append([name] + [", ".join(f"{k} {v:g}" for k, v in by_level[level]["chosen"].items())
                              + f" ({_pct(by_level[level]['chosen_mean_success'])}%)" for level in levels])
        raw = [max(p["mean_success"] for p in by_level[level]["grid"] if p["alpha"] == 1 and p["beta"] == 1)
               for level in levels]
        rows.append([f"{name}, unfiltered"] + [f"alpha 1, beta 1 ({_pct(r)}%)" for r in raw])
    return "\n".join([f"From `{SOURCES['trackers']}` ({where(record)}): the {record['split']} split, "
                      f"{record['episodes_per_scenario']} episodes per scenario and grid point "
                      f"({points} points). Chosen gains (mean success over the suite), and the best unfiltered "
                      "point (raw reports, velocity from the last two):",
                      "", _table(["planner", *levels], rows)])


def _learned(methods: dict) -> list[str]:
    return [label for label, m in methods.items() if "planner" not in m["source"]]


def sensing_table(record: dict | None, source: str = "sensing") -> str:
    """Success % [95% interval] per sensing level, method and scenario of `SOURCES[source]`."""
    if record is None:
        return "Not yet run (`python -m studies.sensing.noise_study --split test` writes the record)."
    suite = record["scenarios"]
    names = {"sensing_position_noise": "position noise {} m", "sensing_miss_probability": "miss {}",
             "sensing_false_positive_rate": "phantom {} per empty slot", "sensing_latency": "latency {} steps",
             "sensing_pose_noise": "pose noise {} m"}
    levels = "; ".join(f"**{level}**: " + (", ".join(names[k].format(v) for k, v in values.items()) or "perfect")
                       for level, values in record["levels"].items())
    rows = []
    for level, methods in record["results"].items():
        for label, m in methods.items():
            rows.append([level, label, m["reads"]] + [
                f"{_pct(m['scenarios'][s]['success_rate'])} [{_pct(m['scenarios'][s]['success_ci95'][0])}, "
                f"{_pct(m['scenarios'][s]['success_ci95'][1])}]" for s in suite])
    return "\n".join([f"From `{SOURCES[source]}` ({where(record)}): the {record['split']} split (root seed "
                      f"{record['seed']}), {record['episodes']} episodes per scenario, the same episodes at every "
                      f"level. Levels (per step): {levels}. Success % [95% Wilson interval]:", "",
                      _table(["sensing", "method", "reads", *suite], rows)])


def _validation_studies(folder: str, level: str) -> tuple[dict[str, dict], dict[str, dict]]:
    """({name: record} of the noise studies under `folder`, {planner: its entry at `level`} over all of them)."""
    studies = {}
    for name in sorted(os.listdir(folder)):
        with open(os.path.join(folder, name, "results.json")) as f:
            studies[name] = json.load(f)
    assert all(r["split"] == "validation" for r in studies.values()), "validation studies only"
    planners: dict[str, dict] = {}
    for name, record in studies.items():
        for label, m in record["results"][level].items():
            if "planner" in m["source"]:
                # The studies share their episodes, so a planner played twice must have played the same.
                assert planners.setdefault(label, m)["scenarios"] == m["scenarios"], f"{label} differs in {name}"
    return studies, planners


def validation_candidates(folder: str = "", level: str = "medium") -> list[dict]:
    """Every learned column that reads its tracks in the validation studies under `folder` (SOURCES's
    tracks_validation), scored at `level` against every planner any of them played there: the scenarios on which
    it is at least as good as every planner (`WORDS_RULE`), and its mean success; best first (most such scenarios,
    then mean)."""
    studies, planners = _validation_studies(folder or os.path.join(REPO, SOURCES["tracks_validation"]), level)
    return _ranked(studies, planners, level)


def _ranked(studies: dict[str, dict], planners: dict[str, dict], level: str) -> list[dict]:
    """validation_candidates' rows for studies and planners already loaded by _validation_studies."""
    rows = []
    for name, record in studies.items():
        for label in _learned(record["results"][level]):
            entry = record["results"][level][label]
            if not entry["reads"].endswith("of the tracks"):
                continue
            words = against_planners({**planners, label: entry}, label, record["scenarios"])
            reached = [s for s, (word, _, _) in words.items() if word != "behind"]
            rates = [entry["scenarios"][s]["success_rate"] for s in record["scenarios"]]
            rows.append({"label": label, "study": name, "reached": reached, "words": {s: w for s, (w, _, _) in
                                                                                     words.items()},
                         "paired": all(d.paired for _, _, d in words.values()),
                         "mean_success": sum(rates) / len(rates),
                         "rates": dict(zip(record["scenarios"], rates)), "episodes": record["episodes"],
                         "provenance": record["provenance"]})
    return sorted(rows, key=lambda r: (-len(r["reached"]), -r["mean_success"]))


def tracks_validation() -> str:
    """The candidates for a look at a policy trained on tracks, scored by the rule the Makefile states."""
    folder = os.path.join(REPO, SOURCES["tracks_validation"])
    if not os.path.isdir(folder):
        return "Not yet run (`make noise-study-tracks-validation` writes the records)."
    studies, planners = _validation_studies(folder, "medium")
    rows = _ranked(studies, planners, "medium")
    scenarios = list(rows[0]["rates"])
    best = [max(planners, key=lambda p, s=s: planners[p]["scenarios"][s]["success_rate"]) for s in scenarios]
    table = [["best tracked planner", ""] + [f"{_pct(planners[p]['scenarios'][s]['success_rate'])} ({p})"
                                             for p, s in zip(best, scenarios)] + ["", ""]]
    played = {label for e in load("test_log") for label in logged_labels(e)}
    table += [[r["label"] + (" (played on a test read)" if r["label"] in played else ""), f"`{r['study']}`"]
             + [f"{_pct(r['rates'][s])} ({r['words'][s]})" for s in scenarios]
             + [str(len(r["reached"])), _pct(r["mean_success"])] for r in rows]
    return "\n".join([f"From `{SOURCES['tracks_validation']}/*/results.json` (the first candidate's: "
                      f"{where(rows[0])}): the validation split at `medium`, {rows[0]['episodes']} episodes "
                      f"per scenario. Success % and the word against every tracked planner ({WORDS_RULE}); ranked by "
                      "the scenarios at least as good, then mean success. These candidates were chosen in their "
                      "time by an older rule (the interval's upper end reaching the best planner's rate, retired in "
                      "issue 34), which chose the ones marked as played on a test read; the words here are today's, "
                      f"{_pairing(r['paired'] for r in rows)}:", "",
                      _table(["candidate", "study", *scenarios, "scenarios as good or better", "mean success %"],
                             table)])


def tracks_members() -> str:
    """The first fine-tune's members, each alone, in the trap at `medium` on validation."""
    folder = os.path.join(REPO, SOURCES["tracks_members"])
    if not os.path.isdir(folder):
        return "Not yet run (`make noise-study-tracks-finetune-members` writes the records)."
    studies, _ = _validation_studies(folder, "medium")
    rows = []
    for record in studies.values():
        for label in _learned(record["results"]["medium"]):
            trap = record["results"]["medium"][label]["scenarios"]["trap"]
            rows.append([label, f"{_pct(trap['success_rate'])} [{_pct(trap['success_ci95'][0])}, "
                                f"{_pct(trap['success_ci95'][1])}]", _pct(trap["timeout_rate"])])
    first = next(iter(studies.values()))
    return "\n".join([f"From `{SOURCES['tracks_members']}/*/results.json` ({where(first)}): the trap at `medium`, "
                      f"{first['episodes']} validation episodes, each member greedy on its own:", "",
                      _table(["member", "success % [95% interval]", "timeouts %"], rows)])


def sensing_table_and_verdict(source: str) -> str:
    """`SOURCES[source]`'s noise study as its table and, below it, its verdict."""
    record = load_if_made(source)
    return sensing_table(record, source) + "\n\n" + sensing_verdict(record, load("results"))


def sensing_verdict(record: dict | None, comparison: dict) -> str:
    """The zero-noise methods against the comparison's table; then, per level and scenario, each learned policy
    against every tracked planner in the words of `WORDS_RULE`."""
    if record is None:
        return "Not yet run."
    lines = []
    none = record["results"].get("none", {})
    same_split = comparison["split"] == record["split"] and comparison["seed"] == record["seed"]
    # Every method in both files, planners and learned policies alike: at "none" the study is the comparison.
    checked = [(label, s) for label in none if label in comparison["methods"]
               for s in record["scenarios"] if s in comparison["methods"][label]["scenarios"]]
    if checked and same_split:
        outside = [f"{label} on {s}" for label, s in checked
                   if not (none[label]["scenarios"][s]["success_ci95"][0]
                           <= comparison["methods"][label]["scenarios"][s]["success_rate"]
                           <= none[label]["scenarios"][s]["success_ci95"][1])]
        lines.append(f"- none: of {len(checked)} method-scenario pairs, the comparison table's rate "
                     f"({comparison['episodes']} episodes of the same split, of which these {record['episodes']} are "
                     f"the first) lies inside the study's 95% interval for {len(checked) - len(outside)}"
                     + (f"; outside for {', '.join(outside)}" if outside else "") + ".")
    for level, methods in record["results"].items():
        for learned in _learned(methods):
            words = against_planners(methods, learned, record["scenarios"])
            counts = {w: [s for s, (word, _, _) in words.items() if word == w] for w in paired_comparison.WORDS}
            behind = [f"{s} ({worded(words[s][2])} against {words[s][1]})" for s in counts["behind"]]
            lines.append(f"- {level}, {learned}: better than every planner on {len(counts['better'])}, as good on "
                         f"{len(counts['as good'])}, behind on {len(counts['behind'])} of "
                         f"{len(record['scenarios'])} scenarios" + (f" ({'; '.join(behind)})" if behind else "") + ".")
    if lines:
        flags = [d.paired for methods in record["results"].values() for learned in _learned(methods)
                 for _, _, d in against_planners(methods, learned, record["scenarios"]).values()]
        lines.append(f"- The words: {WORDS_RULE}; here {_pairing(flags)}.")
    return "\n".join(lines)


def sensing_drops(record: dict | None) -> str:
    """Each method's success at none, medium and high, per scenario, in one line of points."""
    if record is None:
        return "Not yet run."
    levels = [level for level in ("none", "medium", "high") if level in record["results"]]
    methods = list(record["results"][levels[0]])
    rows = [[label] + [" / ".join(_pct(record["results"][level][label]["scenarios"][s]["success_rate"])
                                  for level in levels) for s in record["scenarios"]] for label in methods]
    return "\n".join([f"Success % at {' / '.join(levels)}, from `{SOURCES['sensing']}` (the table above):", "",
                      _table(["method", *record["scenarios"]], rows)])


def sensing_cost(record: dict | None) -> str:
    """Env steps/s with and without the detector (benchmarks/sensing_cost.py)."""
    if record is None:
        return "Not yet measured (`make bench-sensing` writes the record)."
    base = record["rows"][0]["steps_per_s"]
    table = [[r["world"], _num(r["steps_per_s"]), f"{r['steps_per_s'] / base:.2f}x"] for r in record["rows"]]
    return "\n".join([f"From `{SOURCES['sensing_cost']}` ({where(record)}); `{record['command']}`: "
                      f"`{record['scenario']}` with {record['obstacles']} obstacles, "
                      f"{record['rows'][0]['num_envs']} envs, the median of "
                      f"{record['repeats']} runs each, side by side in one run.", "",
                      _table(["world", "env steps/s", "vs truth"], table)])


def headline_table(results: dict, records: dict, noisy: dict | None, log: list[dict]) -> str:
    """The README's one table: the best learned policies against the best planner per scenario, without noise (the
    test-split comparison's member of the one policy for every scenario chosen on validation) and at each noisy
    level of the sensing study's last look (its learned policy on its own tracks, the planners on tracked
    detections). Each cell has the word of the learned policy against every planner (`WORDS_RULE`)."""
    methods, suite = results["methods"], results["scenarios"]
    members = [label for label in _learned(methods)
               if os.path.basename(os.path.normpath(methods[label]["source"]["run_dir"])) == HEADLINE]
    if not members or HEADLINE not in records:
        return "Not yet evaluated (`make train-mixture-pqn`, then `make evaluate-mixture-pqn`)."
    chosen = chosen_seed(records[HEADLINE]["eval"])
    clean = next(m for m in members if methods[m]["source"]["seed_index"] == chosen)
    pairing: list[bool] = []

    def cell(entries: dict, learned: str, scenario: str) -> str:
        planners = [p for p in entries if p not in _learned(entries)]
        best = max(entries[p]["scenarios"][scenario]["success_rate"] for p in planners)
        word, _, difference = against_planners({p: entries[p] for p in planners} | {learned: entries[learned]},
                                               learned, [scenario])[scenario]
        pairing.append(difference.paired)
        return f"{_pct(entries[learned]['scenarios'][scenario]['success_rate'])} / {_pct(best)} {word}"

    ordered = sorted(members, key=lambda m: methods[m]["source"]["seed_index"])

    def every_member(scenario: str) -> str:
        rates = [methods[m]["scenarios"][scenario]["success_rate"] for m in ordered]
        return " / ".join(_pct(r) for r in rates) + f" (mean {_pct(sum(rates) / len(rates))})"

    seeds = ", ".join(f"seed {methods[m]['source']['seed_index']}" for m in ordered)
    header = ["scenario", "no noise", f"no noise, every member ({seeds})"]
    columns = [lambda s: cell(methods, clean, s), every_member]
    reads = test_reads(log).get(results["test_seed"], {"reads": []})["reads"]
    line = (f"**Development figures**: the test root they were drawn from (seed {results['test_seed']}) was read "
            f"{len(reads)} times while designs changed after reads (`{SOURCES['test_log']}`), and is retired for "
            "claims; the sealed final look will replace this table. "
            f"Success %, the learned policy / the best planner on that scenario, and the learned policy's word "
            f"against every planner: {WORDS_RULE}. No noise: `{clean}` (one PQN for every scenario, the member "
            f"chosen on validation) against every planner on the true state, {results['episodes']} {results['split']} "
            f"episodes per scenario, from `{SOURCES['results']}`, with every member of its run beside it.")
    if noisy is not None:
        levels = [level for level in noisy["results"] if level != "none"]
        learned = _learned(noisy["results"][levels[0]])[0]
        for level in levels:
            header.append(level)
            columns.append(lambda s, level=level: cell(noisy["results"][level], learned, s))
        line += (f" Noisy sensing ({', '.join(levels)}): `{learned}` on its own tracks against the planners on "
                 f"tracked detections, {noisy['episodes']} {noisy['split']} episodes per scenario and level, from "
                 f"`{SOURCES['sensing_third']}`.")
    table = _table(header, [[s] + [column(s) for column in columns] for s in suite])
    return "\n".join([line + f" Words: {_pairing(pairing)}.", "", table])


def look_headline(look: dict, log: list[dict]) -> str:
    """The README's table from the sealed final look (studies/final_look): at each level, every learned member of
    each run beside the best planner there, each member's success % and its word against every planner (the
    strictest, paired over the same episodes), and the members' mean."""
    reads = test_reads(log).get(look["seed"], {"reads": []})["reads"]
    lines = [f"From the sealed final look (`{SOURCES['final_look']}`, {where(look)}): its plan committed at "
             f"{look['plan_commit'][:10]} before any episode was played, {look['episodes']} episodes per scenario "
             f"and level on the split derived from that commit (root {look['seed']}, read {len(reads)} time"
             f"{'' if len(reads) == 1 else 's'} by the test log), every member of each run shown. Success %, and each "
             f"member's word against every planner at that level: {PAIRED_WORDS_RULE}."]
    if not all(cell["paired"] for by_member in look["verdicts"].values() for cells in by_member.values()
               for cell in cells.values()):  # a look's record keeps every episode's outcome: never so of a real look
        raise ValueError(f"{SOURCES['final_look']}: a comparison is unpaired; the look keeps every episode's outcome")
    for level, methods in look["results"].items():
        planners = [label for label, m in methods.items() if "planner" in m["source"]]
        runs: dict[str, list[str]] = {}
        for label, m in methods.items():
            if label not in planners:
                runs.setdefault(os.path.normpath(m["source"]["run_dir"]), []).append(label)
        title = "No noise" if level == "none" else f"Sensing level {level}"
        if not runs:
            lines += ["", f"**{title}**: the planners alone, no learned policy was planned here."]
        for run, members in runs.items():
            members.sort(key=lambda m: methods[m]["source"]["seed_index"])
            header = ["scenario", "best planner", *(f"seed {methods[m]['source']['seed_index']}" for m in members),
                      "mean"]
            rows = []
            for scenario in look["scenarios"]:
                best = max(planners, key=lambda p: methods[p]["scenarios"][scenario]["success_rate"])
                cells = []
                for m in members:
                    verdict = look["verdicts"][level][m][scenario]
                    cells.append(f"{_pct(methods[m]['scenarios'][scenario]['success_rate'])} {verdict['word']}")
                mean = np.mean([methods[m]["scenarios"][scenario]["success_rate"] for m in members])
                rows.append([scenario, f"{_pct(methods[best]['scenarios'][scenario]['success_rate'])} ({best})",
                             *cells, _pct(mean)])
            words = [look["verdicts"][level][m][s]["word"] for m in members for s in look["scenarios"]]
            planner_reads = sorted({methods[p]["reads"] for p in planners})
            exact = ", exact without noise" if level == "none" else ""
            lines += ["", f"**{title}**: `{run}`, every member (reading "
                          f"{', '.join(sorted({methods[m]['reads'] for m in members}))}{exact}), against the planners "
                          f"reading {', '.join(planner_reads)} "
                          f"({', '.join(f'{words.count(w)} {w}' for w in ('better', 'as good', 'behind'))} "
                          f"of {len(words)} member-scenario comparisons):", "", _table(header, rows)]
    return "\n".join(lines)


def performance_headline(train: dict, record: dict | None) -> str:
    """The README's two performance figures, each a ratio measured side by side in one run on one machine."""
    torch = train.get("torch")
    lines = []
    if torch:
        lines.append(f"The fused DQN at the paper's settings runs {train['fused_over_torch']:.2f}x the env steps per "
                     f"second of an SB3-style PyTorch {torch['version']} DQN ({where(train)}; `{SOURCES['train']}`).")
    def preset_row(preset: str) -> dict | None:
        """The row that trains `preset` with its own torso (the table also times other torsos)."""
        torso = PRESETS[preset].get("conv_features", TrainConfig().conv_features)
        rows = [r for r in (record or {}).get("rows", []) if r["preset"] == preset and r["framework"] == "jax"
                and tuple(r["config"]["conv_features"]) == tuple(torso)]
        return rows[0] if rows else None

    pqn, dqn = preset_row("pqn"), preset_row("default")
    if pqn and dqn and pqn["seconds_to_threshold"] and dqn["seconds_to_threshold"]:
        whole = dqn["seconds_to_threshold"] / pqn["seconds_to_threshold"]
        bare = dqn["seconds_to_threshold_no_compile"] / pqn["seconds_to_threshold_no_compile"]
        lines.append(f"The PQN preset reaches {_pct(record['threshold'])}% greedy success on {record['episodes']} "
                     f"validation episodes of {record['env']} in {_num(pqn['seconds_to_threshold'], 1)} s, compile "
                     f"included, the DQN default in {_num(dqn['seconds_to_threshold'], 1)} s: {whole:.1f}x "
                     f"({bare:.1f}x with compile excluded)")
        sb3 = next((r for r in record["rows"] if r["framework"] == "torch" and r["algorithm"] == "dqn"
                    and r["seconds_to_threshold"]), None)
        if sb3:
            ratio = sb3["seconds_to_threshold"] / pqn["seconds_to_threshold"]
            lines[-1] += (f"; Stable-Baselines3's DQN (PyTorch {sb3['torch']}) takes "
                          f"{_num(sb3['seconds_to_threshold'], 1)} s, {ratio:.1f}x the PQN preset's time")
        peer = next((r for r in record["rows"] if r["framework"] == "torch" and r["algorithm"] == "pqn"
                     and r["seconds_to_threshold"]), None)
        if peer:
            ratio = pqn["seconds_to_threshold"] / peer["seconds_to_threshold"]
            bare = pqn["seconds_to_threshold_no_compile"] / peer["seconds_to_threshold_no_compile"]
            lines[-1] += (f"; a compact PyTorch PQN with the preset's numbers takes "
                          f"{_num(peer['seconds_to_threshold'], 1)} s, setup included: the JAX preset takes "
                          f"{ratio:.1f}x its time ({bare:.1f}x without setup; the medians need "
                          f"{_num(pqn['env_steps_to_threshold'])} and {_num(peer['env_steps_to_threshold'])} env "
                          "steps, so the gap is as much sample efficiency over three seeds as speed)")
        lines[-1] += f" ({where(record)}; `{SOURCES['threshold']}`)."
    return " ".join(lines) or "Not yet measured."


def first_run(record: dict | None) -> str:
    """How long `make train` takes a new user, and what it gives, from its timed record."""
    if record is None:
        return "Not yet timed (`python benchmarks/first_run.py` writes the record)."
    r = record["run"]
    low, high = r["success_ci95"]
    return (f"On {where(record)}, `jaxplan train --preset quickstart` (what `make train` runs) printed its first "
            f"progress line {r['first_line_s']:.0f} s after training started (its first real update at "
            f"{r['first_update_s']:.0f} s, the first checkpoint at {r['first_checkpoint_s']:.0f} s) and ended "
            f"after {r['total_s'] / 60:.1f} minutes with a policy at {_pct(r['success'])}% success (95% interval "
            f"{_pct(low)} to {_pct(high)}) on {r['episodes']:,} validation episodes of crossing "
            f"(`{SOURCES['first_run']}`, `{record['command']}`).")


def kill_loop(record: dict | None) -> str:
    """What the kill -9 loop found, from its record."""
    if record is None:
        return "Not yet run (`python benchmarks/kill_loop.py` writes the record)."
    killed = [k for k in record["kills"] if k["killed"]]
    v = record["verdicts"]
    same = ("identical to" if record["identical"] else "different from")
    return (f"On {where(record)}, a tiny run killed with SIGKILL at {len(killed)} moments, each drawn at random "
            f"between its process's start and {record['window_s']:.0f} s past its start-up ({record['startup_s']:.0f} "
            f"s to the first progress line), and resumed with `--resume` after each, ended "
            f"{same} the uninterrupted run: its {len(v['params_steps'])} params files, metrics rows, eval.json, final "
            f"TrainState and list of files; evaluation of the folder plays step {v['evaluation_plays_step']:,}, its "
            f"newest (`{SOURCES['kill_loop']}`, `{record['command']}`).")


def confirm_new_episodes(confirm: dict | None, look: dict | None, log: list[dict]) -> str:
    """The confirmation's episodes that its look had not played (200-499 of 500): counts are the confirmation's
    less the look's, since episode i is the same episode in any batch and every method here is deterministic
    given its episode's key (`rollouts`); compared from those counts alone (unpaired)."""
    if confirm is None or look is None:
        return "Not yet run."
    assert confirm["seed"] == look["seed"] and confirm["episodes"] > look["episodes"]
    new = confirm["episodes"] - look["episodes"]
    methods, before = confirm["results"]["medium"], look["results"]["medium"]
    count = lambda entry, n: round(entry["success_rate"] * n)  # noqa: E731
    fresh = {label: {s: count(m["scenarios"][s], confirm["episodes"]) - count(before[label]["scenarios"][s],
                                                                            look["episodes"])
                     for s in confirm["scenarios"]} for label, m in methods.items()}
    learned = _learned(methods)[0]
    planners = [label for label in methods if label != learned]
    earlier = [e for e in test_reads(log).get(confirm["seed"], {"reads": []})["reads"]
               if e["date"] < confirm["provenance"]["date"]]
    rows = []
    for s in confirm["scenarios"]:
        best = max(planners, key=lambda p, s=s: fresh[p][s])
        worst = min((paired_comparison.unpaired(fresh[learned][s], new, fresh[p][s], new) for p in planners),
                    key=lambda d: d.low)
        rows.append([s, _pct(fresh[learned][s] / new), f"{_pct(fresh[best][s] / new)} ({best})", worded(worst)])
    return "\n".join([f"The confirmation's {new} episodes that the look before it had not played (episodes "
                      f"{look['episodes']} to {confirm['episodes'] - 1} at `medium`; each count is the "
                      f"confirmation's less the look's, the first {look['episodes']} being the same episodes played "
                      "the same way): success % and the word against every tracked planner (unpaired: these "
                      f"records predate per-episode outcomes). Development figures all the same: this root had been "
                      f"read {len(earlier)} times before the confirmation.", "",
                      _table(["scenario", f"`{learned}`", "best tracked planner", "word (strictest planner)"], rows)])


def diagnosis(record: dict | None) -> str:
    """Per member of a run, where it fails on validation (studies/recipe/diagnose.py), and its training curve."""
    if record is None:
        return "Not yet run (`make diagnose` writes the record)."
    rows = []
    for member, scenarios in record["members"].items():
        for s, r in scenarios.items():
            if r["success_rate"] == 1.0:
                continue
            stall, hit = r["stall"], r["collision"]
            progress = lambda d: "" if d["progress_median"] is None else f"{100 * d['progress_median']:.0f}%"  # noqa: E731
            near = lambda d: "" if d["obstacles_near_median"] is None else f"{d['obstacles_near_median']:g}"  # noqa: E731
            rows.append([f"seed {member}", s, _pct(r["success_rate"]), str(hit["count"]), progress(hit), near(hit),
                         str(stall["count"]), progress(stall), near(stall)])
    curves = [[f"seed {m}", _pct(c["best_success"]), _pct(c["last_success"]),
               "" if c["epsilon_at_50"] is None else f"{c['epsilon_at_50']:.2f}",
               "" if c["epsilon_at_80"] is None else f"{c['epsilon_at_80']:.2f}", f"{c['mean_q'][-1]:.2f}"]
              for m, c in record["curves"].items()]
    return "\n".join([
        f"From `{SOURCES['diagnosis']}` ({where(record)}), `{record['command']}`: `{record['run']}`, each member "
        f"greedy on the first {record['episodes']} validation episodes of every suite scenario (scenarios a member "
        "passes every time are left out). Progress is the share of the start-to-goal distance covered when the "
        "episode ended; near, the obstacles within 1.5 m of the robot then (medians over the failures):", "",
        _table(["member", "scenario", "success %", "collisions", "progress at collision", "near at collision",
                "stalls", "progress at stall", "near at stall"], rows), "",
        "Training curve, pooled over the mixture (the rerun predates the per-scenario columns): success % of the "
        "training episodes, best and last log; epsilon when success first passed 50% and 80%; the last mean Q:", "",
        _table(["member", "best success %", "last success %", "epsilon at 50%", "epsilon at 80%", "last mean Q"],
               curves)])


RULE_MARGIN = 0.02  # studies/recipe/README.md, rule 3: a candidate must beat the recipe's score by 2 points


def clears_the_margin(score: float, recipe_score: float) -> bool:
    """Rule 3: a candidate's score at least RULE_MARGIN above the recipe's. Scores are means of whole episodes
    over 200: a rounding error must not decide the edge."""
    return score >= recipe_score + RULE_MARGIN - 1e-9
RULE_TIE = 0.005  # rule 2: scores within half a point tie


def _sweep_members(folder: str) -> tuple[list[dict], dict[str, dict[str, dict]], dict]:
    """A kept sweep's settings (in sweep.json's order), each setting's members' eval.json entries by its label
    (`jaxplan.training.sweep.label`, the folder's name), and the first setting's eval.json provenance.

    A folder without sweep.json holds one kept sweep per subfolder, one program each, for a knob that shapes the
    program (total_env_steps): each setting then also carries the config fields that differ between the parts
    (from its config.json), and its label names them."""
    if not os.path.isfile(os.path.join(folder, "sweep.json")):
        parts = sorted((os.path.join(folder, d) for d in os.listdir(folder)
                        if os.path.isfile(os.path.join(folder, d, "sweep.json"))), key=lambda d: (len(d), d))
        if len(parts) < 2:
            raise ValueError(f"{folder}: a sweep kept in parts needs two or more subfolders with a sweep.json")
        kept = [_sweep_members(part) for part in parts]
        members = []  # (setting, its members' eval.json entries, its config.json), every part's in order
        for part, (settings, evals, _) in zip(parts, kept):
            for setting, entries in zip(settings, evals.values()):
                with open(os.path.join(part, "settings", sweep_label(setting), "config.json")) as f:
                    members.append((setting, entries, json.load(f)))
        swept = {k for setting, _, _ in members for k in setting}
        configs = [config for _, _, config in members]
        shaping = [k for k in configs[0] if k not in ("run_dir", "seed", *swept)
                   and len({json.dumps(c.get(k)) for c in configs}) > 1]
        if not shaping or not all(isinstance(configs[0][k], (int, float)) for k in shaping):
            raise ValueError(f"{folder}: its parts must differ in numeric config fields, they differ in {shaping}")
        all_settings = [{**{k: config[k] for k in shaping}, **setting} for setting, _, config in members]
        all_evals = {", ".join(f"{k}={config[k]}" for k in shaping) + " " + sweep_label(setting): entries
                     for setting, entries, config in members}
        if len(all_evals) != len(all_settings):
            raise ValueError(f"{folder}: two settings of its parts share a label")
        commits = {first["provenance"]["commit"] for _, _, first in kept}
        if len(commits) > 1:
            raise ValueError(f"{folder}: its parts ran at different commits {sorted(commits)}: keep them apart")
        return all_settings, all_evals, kept[0][2]
    with open(os.path.join(folder, "sweep.json")) as f:
        settings = json.load(f)["settings"]
    evals, first = {}, None
    for setting in settings:
        with open(os.path.join(folder, "settings", sweep_label(setting), "eval.json")) as f:
            evaluation = json.load(f)
        first = first or evaluation
        evals[sweep_label(setting)] = {k: v for k, v in evaluation.items() if k.startswith("seed_")}
    return settings, evals, first


def _recipe_value(recipe: dict, knob: str) -> float:
    """The value a recipe (a preset's fields) gives a swept knob: a TrainConfig field, or env.FIELD from its
    env_overrides, else the EnvParams default."""
    config = TrainConfig(**recipe)
    if knob.startswith("env."):
        field = knob[len("env."):]
        overrides = dict(config.env_overrides)
        from jaxplan.world.params import EnvParams

        return float(overrides.get(field, EnvParams.__dataclass_fields__[field].default))
    return float(getattr(config, knob))


def recipe_sweep(name: str, recipe: dict, planners: dict | None) -> str:
    """One kept sweep of the recipe study, judged by its rule: every seed's validation success per scenario, each
    setting's score (the worst seed's mean), each seed's words against every true-state planner (paired over the
    same episodes), each candidate against the recipe seed by seed (common random numbers), and the verdict."""
    folder = os.path.join(REPO, SOURCES["recipe_sweeps"], name)
    if not os.path.isdir(folder):
        return f"Not yet run (`make sweep-{name}` writes the record)."
    settings, evals, first = _sweep_members(folder)
    labels = list(evals)
    # The recipe is the setting whose every swept knob has the recipe's value.
    control = next(label for label, setting in zip(labels, settings)
                   if all(_recipe_value(recipe, k) == v for k, v in setting.items()))
    scenarios = list(next(iter(evals[control].values())))
    means = {label: {seed: sum(r[s]["success_rate"] for s in scenarios) / len(scenarios) for seed, r in e.items()}
             for label, e in evals.items()}
    score = {label: min(m.values()) for label, m in means.items()}
    rows = []
    for label in labels:
        for seed, results in evals[label].items():
            rows.append([label + (" (the recipe)" if label == control else ""), seed.replace("_", " ")]
                        + [_pct(results[s]["success_rate"]) for s in scenarios] + [_pct(means[label][seed])])
        rows.append([f"**{label} score**", "worst seed"] + [""] * len(scenarios) + [f"**{_pct(score[label])}**"])
    lines = [f"From `{SOURCES['recipe_sweeps']}/{name}/` (its settings' `eval.json`, {where(first)}): "
             f"greedy success % on the first {next(iter(evals[control].values()))[scenarios[0]]['episodes']} "
             "validation episodes of every suite scenario, every seed, and each setting's score by the rule (its "
             "worst seed's mean):", "",
             _table(["setting", "seed", *scenarios, "mean"], rows)]
    if planners is not None:
        words = []
        for label in labels:
            for seed, results in evals[label].items():
                verdicts = seed_against_planners(planners, results, scenarios)
                behind = [s for s, (w, _, _) in verdicts.items() if w == "behind"]
                words.append([label, seed.replace("_", " "), str(len(scenarios) - len(behind)),
                              ", ".join(f"{s} ({worded(verdicts[s][2])} against {verdicts[s][1]})" for s in behind)
                              or "none"])
        lines += ["", f"Each seed against every true-state planner on the same episodes "
                      f"(`{SOURCES['recipe_planners']}`), the strictest comparison deciding ({WORDS_RULE}):", "",
                  _table(["setting", "seed", "scenarios as good or better", "behind on"], words)]
    versus_recipe = []
    for label in labels:
        if label == control:
            continue
        cells = []
        for s in scenarios:
            pooled = lambda of, s=s: np.concatenate([paired_comparison.successes_of(of[k][s]["outcomes"])  # noqa: E731
                                                     for k in evals[control]])
            mine, base = pooled(evals[label]), pooled(evals[control])
            cells.append(worded(paired_comparison.paired(mine, base)))
        versus_recipe.append([label, *cells])
    if versus_recipe:
        lines += ["", "Each candidate against the recipe, every seed paired with the recipe's seed of the same "
                      "training keys and every episode with the same episode (all seeds pooled):", "",
                  _table(["candidate", *scenarios], versus_recipe)]
    candidates = [label for label in labels if label != control]
    top = max((score[label] for label in candidates), default=None)
    # Rule 2: scores within half a point tie, and the tie goes to the higher mean over seeds.
    tied = [label for label in candidates if score[label] >= top - RULE_TIE - 1e-9] if candidates else []
    best = max(tied, key=lambda label: np.mean(list(means[label].values())), default=None)
    if best is not None and clears_the_margin(score[best], score[control]):
        verdict = (f"**{best} replaces the recipe**: its score is {_pct(score[best])}% against the recipe's "
                   f"{_pct(score[control])}%, at least {100 * RULE_MARGIN:.0f} points above it.")
    else:
        verdict = (f"**The recipe stays**: no candidate's score is {100 * RULE_MARGIN:.0f} points above the recipe's "
                   f"{_pct(score[control])}% (the best, {best}: {_pct(score[best]) + '%' if best else '-'}).")
    return "\n".join(lines + ["", "By the rule: " + verdict])


BAR_SUCCESS = 0.95  # issue 35: every seed at least 95% on every scenario
BAR_MINUTES = 60  # issue 35: five fresh seeds trained in one program within 60 minutes on two cores


def _component_curves(path: str) -> str:
    """Each seed's training curve per component of the mixture (metrics.csv's success_rate/NAME columns): the
    training success over the last quarter of the run, and where the trap's first passed 80%; "" without them."""
    if not os.path.isfile(path):
        return ""
    with open(path) as f:
        rows = list(csv.DictReader(f))
    components = [k.split("/", 1)[1] for k in (rows[0] if rows else {}) if k.startswith("success_rate/")]
    if not components:
        return ""
    last = max(int(r["env_steps"]) for r in rows)
    table = []
    for seed in sorted({r["seed"] for r in rows}, key=int):
        mine = [r for r in rows if r["seed"] == seed]
        late = [r for r in mine if int(r["env_steps"]) > 0.75 * last]

        def late_rate(name, late=late):  # episodes-weighted over the last quarter's logs
            episodes = sum(int(r[f"episodes/{name}"]) for r in late)
            successes = sum(float(r[f"success_rate/{name}"] or 0) * int(r[f"episodes/{name}"]) for r in late)
            return _pct(successes / episodes) if episodes else ""

        passed = next((r for r in mine if r.get("success_rate/trap") and float(r["success_rate/trap"]) >= 0.8), None)
        table.append([f"seed {seed}", *(late_rate(c) for c in components),
                      f"{int(passed['env_steps']):,} (epsilon {float(passed['epsilon']):.2f})" if passed else "never"])
    return ("Training curves per scenario of the mixture (metrics.csv): each seed's training success % over the last "
            "quarter of the run (epsilon-greedy play), and the env step at which its trap's training success first "
            "reached 80%:\n\n" + _table(["seed", *components, "trap first at 80%"], table))


def recipe_check(name: str, planners: dict | None) -> str:
    """The bar on a fresh run of the chosen recipe (studies/recipe/README.md, rule 4): every seed's validation
    success per scenario, the cells under 95%, every seed's words against every true-state planner (paired, the
    strictest deciding), the training time, and whether the bar is met."""
    folder = os.path.join(REPO, SOURCES["recipe_checks"], name)
    if not os.path.isfile(os.path.join(folder, "eval.json")):
        return f"Not yet run (`make {name}` writes the record)."
    with open(os.path.join(folder, "eval.json")) as f:
        evaluation = json.load(f)
    seeds = {k: v for k, v in evaluation.items() if k.startswith("seed_")}
    scenarios = list(next(iter(seeds.values())))
    rows = [[seed.replace("_", " ")] + [_pct(r[s]["success_rate"]) + ("" if r[s]["success_rate"] >= BAR_SUCCESS
                                                                        else " (under 95)") for s in scenarios]
            for seed, r in seeds.items()]
    low = [(seed, s) for seed, r in seeds.items() for s in scenarios if r[s]["success_rate"] < BAR_SUCCESS]
    minutes = evaluation["train_wall_s"] / 60
    lines = [f"From `{SOURCES['recipe_checks']}/{name}/eval.json` ({where(evaluation)}): {len(seeds)} fresh seeds "
             f"trained in one program in {minutes:.1f} minutes (compile included), each greedy on the first "
             f"{seeds[next(iter(seeds))][scenarios[0]]['episodes']} validation episodes of every suite scenario "
             "(success %):", "", _table(["seed", *scenarios], rows)]
    behind_any = None
    if planners is not None:
        words, behind_any = [], 0
        for seed, results in seeds.items():
            verdicts = seed_against_planners(planners, results, scenarios)
            behind = [s for s, (w, _, _) in verdicts.items() if w == "behind"]
            behind_any += len(behind)
            words.append([seed.replace("_", " ")] + [f"{worded(verdicts[s][2])} against {verdicts[s][1]}"
                                                     for s in scenarios])
        lines += ["", f"Each seed against every true-state planner on the same episodes "
                      f"(`{SOURCES['recipe_planners']}`), the strictest comparison shown ({WORDS_RULE}):", "",
                  _table(["seed", *scenarios], words)]
    curves = _component_curves(os.path.join(folder, "metrics.csv"))
    if curves:
        lines += ["", curves]
    met = not low and behind_any == 0 and minutes <= BAR_MINUTES
    parts = [f"{len(low)} seed-scenario cell(s) under 95%" if low else "every seed at 95% or more everywhere",
             "every seed as good as the planners everywhere" if behind_any == 0 else
             f"{behind_any} seed-scenario cell(s) behind a planner" if behind_any else "no planner record",
             f"trained in {minutes:.1f} of {BAR_MINUTES} minutes"]
    return "\n".join(lines + ["", f"The bar: **{'met' if met else 'missed'}** ({'; '.join(parts)})."])


def recipe_noisy_check(name: str, level: str = "medium") -> str:
    """The noisy-sensing half of the bar: every member of the recipe trained on its world's tracks against every
    tracked planner at `level` on validation (the noise study's record), paired, the strictest deciding."""
    path = os.path.join(REPO, SOURCES["recipe_checks"], name, "results.json")
    if not os.path.isfile(path):
        return f"Not yet run (`make {name}` writes the record)."
    with open(path) as f:
        results = json.load(f)
    methods = results["results"][level]
    scenarios = results["scenarios"]
    members = [label for label, m in methods.items() if "planner" not in m["source"]]
    rows, behind = [], 0
    for label in members:
        verdicts = against_planners(methods, label, scenarios)
        behind += sum(w == "behind" for w, _, _ in verdicts.values())
        rows.append([label] + [f"{_pct(methods[label]['scenarios'][s]['success_rate'])}: "
                               f"{worded(verdicts[s][2])} against {verdicts[s][1]}" for s in scenarios])
    planner_rows = [[label] + [_pct(m["scenarios"][s]["success_rate"]) for s in scenarios]
                    for label, m in methods.items() if "planner" in m["source"]]
    verdict = ("met: every member as good as every tracked planner on every scenario" if not behind else
               f"missed: {behind} member-scenario cell(s) behind a tracked planner")
    return "\n".join([
        f"From `{SOURCES['recipe_checks']}/{name}/results.json` ({where(results)}): sensing level {level} "
        f"({results['levels'][level]}), the first {results['episodes']} validation episodes of every suite scenario; "
        "the planners read their tuned tracker's tracks. Success % of the tracked planners:", "",
        _table(["planner", *scenarios], planner_rows), "",
        f"Each member of the recipe, its success % and its words against the strictest tracked planner ({WORDS_RULE}):",
        "", _table(["member", *scenarios], rows), "", f"The noisy half of the bar: **{verdict}**."])


def recipe_play_noise(name: str, check: str, planners: dict | None) -> str:
    """A kept check's members played epsilon-greedy (studies/recipe/play_noise.py): each seed's success per
    scenario at each epsilon, paired against its own greedy play of the same episodes (the check's eval.json) and
    against every true-state planner (the strictest deciding), and the bar (rule 4's figures) at that play."""
    path = os.path.join(REPO, SOURCES["recipe_checks"], name, "results.json")
    if not os.path.isfile(path):
        return f"Not yet run (`make {name}` writes the record)."
    with open(path) as f:
        results = json.load(f)
    with open(os.path.join(REPO, SOURCES["recipe_checks"], check, "eval.json")) as f:
        greedy = json.load(f)
    scenarios = results["scenarios"]
    lines = [f"From `{SOURCES['recipe_checks']}/{name}/results.json` ({where(results)}): every seed of "
             f"`{results['run']}` on the first {results['episodes']} validation episodes of every suite scenario, "
             "its action replaced by a uniform one with the chance epsilon at each step; success %, and the "
             "difference from the same seed's greedy play of the same episodes (the check's `eval.json`) in "
             f"points, worded as against a planner ({WORDS_RULE}):"]
    for epsilon, members in results["epsilons"].items():
        rows, low, behind = [], 0, 0
        for seed, entry in members.items():
            mine = entry["scenarios"]
            cells = []
            for s in scenarios:
                difference = versus(mine[s], greedy[seed][s])
                cells.append(f"{_pct(mine[s]['success_rate'])} ({worded(difference)})")
                low += mine[s]["success_rate"] < BAR_SUCCESS
            rows.append([seed.replace("_", " "), *cells])
            if planners is not None:
                behind += sum(w == "behind" for w, _, _ in seed_against_planners(planners, mine, scenarios).values())
        against = (f"{behind} seed-scenario cell(s) behind a true-state planner" if planners is not None
                   else "no planner record")
        score = min(np.mean([entry["scenarios"][s]["success_rate"] for s in scenarios]) for entry in members.values())
        greedy_score = min(np.mean([greedy[seed][s]["success_rate"] for s in scenarios]) for seed in members)
        # Rules 2 and 3: the worst seed's mean decides; a candidate replaces the recipe 2 points above it.
        verdict = (f"**epsilon {epsilon} at play replaces greedy play**" if clears_the_margin(score, greedy_score)
                   else "**greedy play stays**")
        lines += ["", f"Epsilon {epsilon}:", "", _table(["seed", *scenarios], rows), "",
                  f"At epsilon {epsilon}: {low} seed-scenario cell(s) under 95%; {against} (paired, the "
                  f"strictest of `{SOURCES['recipe_planners']}` deciding). By the rule: {verdict}: its score (the "
                  f"worst seed's mean) is {_pct(score)}% against greedy play's {_pct(greedy_score)}%."]
    return "\n".join(lines)


RECIPE_AFTER_TRAP = {**PRESETS["mixture-pqn"], "params_ema": 0.99,
                     "env_overrides": (*PRESETS["mixture-pqn"]["env_overrides"], ("mixture_trap_weight", 4.0))}
"""The recipe as sweeps 1 and 2 left it (the study's Makefile, RECIPE_AFTER_TRAP): the average at 0.99, the trap
drawn four times as often."""

BLOCKS: dict[str, Callable[[], str]] = {
    "first-run": lambda: first_run(load_if_made("first_run")),
    "kill-loop": lambda: kill_loop(load_if_made("kill_loop")),
    "performance-headline": lambda: performance_headline(load("train"), load_if_made("threshold")),
    # The sealed final look's table once its record is complete; until then the development figures, so marked.
    "headline-table": lambda: (look_headline(load("final_look"), load("test_log"))
                               if (load_if_made("final_look") or {}).get("complete") else
                               headline_table(load("results"), load("runs"), load_if_made("sensing_third"),
                                              load("test_log"))),
    "comparison": lambda: comparison(load("results")),
    "deterministic": lambda: deterministic(load("results")),
    "bars": lambda: bars(load("results")),
    "headline": lambda: headline(load("results"), load("runs")),
    "decisions": lambda: decisions(load("results")),
    "planners": lambda: planners_table(load("tuning")),
    "tuning": lambda: tuning_edges(load("tuning")),
    "runs": lambda: runs(load("runs")),
    "env-throughput": lambda: env_throughput(load("env")),
    "learner-profile": lambda: learner_profile(load_if_made("profile")),
    "pqn-speed": lambda: pqn_speed(load_if_made("pqn_speed")),
    "env-speed": lambda: env_speed(load_if_made("env_speed")),
    "learner-profile-baseline": lambda: learner_profile(load_if_made("profile_baseline"), "profile_baseline"),
    "onednn-prototype": lambda: onednn_prototype(load_if_made("onednn_prototype")),
    "threshold-screen": lambda: threshold_screen(load_if_made("threshold_screen")),
    "threshold-ab": lambda: threshold_ab(load_if_made("threshold_ab")),
    "payoff": lambda: payoff(load_if_made("payoff_eval"), load_if_made("payoff_results"), load("rerun_eval")),
    "speed-bound": lambda: speed_bound(load_if_made("profile"), load_if_made("pqn_speed"), load("update")),
    "train-throughput": lambda: train_throughput(load("train")),
    "update-throughput": lambda: update_throughput(load("update")),
    "update-changes": lambda: update_changes(load("update")),
    "update-bars": lambda: update_bars(load("update"), load("train")),
    "tests": lambda: tests(load_if_made("suite")),
    "test-log": lambda: test_log(load("test_log")),
    "threshold": lambda: threshold(load_if_made("threshold")),
    "torso-table": lambda: torso_table(load_if_made("threshold")),
    "torso-choice": lambda: torso_choice(load_if_made("threshold")),
    "scaling": lambda: scaling(load_if_made("scaling")),
    "compat": lambda: compat(load_if_made("compat")),
    "trackers": lambda: trackers_table(load_if_made("trackers")),
    "sensing": lambda: sensing_table(load_if_made("sensing")),
    "sensing-verdict": lambda: sensing_verdict(load_if_made("sensing"), load("results")),
    "sensing-cost": lambda: sensing_cost(load_if_made("sensing_cost")),
    "sensing-drops": lambda: sensing_drops(load_if_made("sensing")),
    "sensing-ensemble": lambda: sensing_table(load_if_made("sensing_ensemble"), "sensing_ensemble"),
    "sensing-ensemble-verdict": lambda: sensing_verdict(load_if_made("sensing_ensemble"), load("results")),
    "tracks-validation": tracks_validation,
    "sensing-tracks": lambda: sensing_table(load_if_made("sensing_tracks"), "sensing_tracks"),
    "sensing-tracks-verdict": lambda: sensing_verdict(load_if_made("sensing_tracks"), load("results")),
    "sensing-third": lambda: sensing_table(load_if_made("sensing_third"), "sensing_third"),
    "sensing-third-verdict": lambda: sensing_verdict(load_if_made("sensing_third"), load("results")),
    "tracks-members": tracks_members,
    "sensing-third-confirm": lambda: sensing_table_and_verdict("sensing_third_confirm"),
    "diagnosis": lambda: diagnosis(load_if_made("diagnosis")),
    "sweep-ema": lambda: recipe_sweep("ema", PRESETS["mixture-pqn"], load_if_made("recipe_planners")),
    # Sweep 2 runs on the recipe as sweep 1 left it: mixture-pqn with the parameters' average at 0.99.
    "sweep-trap-weight": lambda: recipe_sweep("trap-weight", {**PRESETS["mixture-pqn"], "params_ema": 0.99},
                                              load_if_made("recipe_planners")),
    # Sweeps 3 and 4 run on the recipe as sweeps 1 and 2 left it.
    "sweep-proximity": lambda: recipe_sweep("proximity", RECIPE_AFTER_TRAP, load_if_made("recipe_planners")),
    "sweep-crowd-weight": lambda: recipe_sweep("crowd-weight", RECIPE_AFTER_TRAP, load_if_made("recipe_planners")),
    # Sweep 5 runs on the recipe as the check left it, one program per step count.
    "sweep-env-steps": lambda: recipe_sweep("env-steps", RECIPE_AFTER_TRAP, load_if_made("recipe_planners")),
    "recipe-check": lambda: recipe_check("check", load_if_made("recipe_planners")),
    "recipe-check-noisy": lambda: recipe_noisy_check("check-noisy"),
    "recipe-check-long": lambda: recipe_check("check-long", load_if_made("recipe_planners")),
    "recipe-check-noisy-long": lambda: recipe_noisy_check("check-noisy-long"),
    "recipe-play-noise": lambda: recipe_play_noise("play-noise", "check-long", load_if_made("recipe_planners")),
    "sensing-confirm-new": lambda: confirm_new_episodes(load_if_made("sensing_third_confirm"),
                                                        load_if_made("sensing_third"), load("test_log")),
}


def regenerate(readme: str) -> str:
    """The README with every generated block rewritten from its files."""
    def fill(match: re.Match) -> str:
        name = match["name"]
        if name not in BLOCKS:
            raise ValueError(f"README block {name!r} has no generator; known: {', '.join(BLOCKS)}")
        return match.group(1) + BLOCKS[name]().rstrip("\n") + "\n" + match.group(4)

    return BLOCK.sub(fill, readme)


def main(argv: list[str] | None = None) -> int:
    parser = OneLineParser(prog="python -m studies.report", description=__doc__.splitlines()[0])
    parser.add_argument("--check", action="store_true", help="exit 1 if a document differs from its files")
    args = parser.parse_args(argv)
    out_of_date = []
    for document in DOCUMENTS:
        path = os.path.join(REPO, document)
        with open(path) as f:
            current = f.read()
        fresh = regenerate(current)
        if args.check:
            stale = [m["name"] for m, n in zip(BLOCK.finditer(current), BLOCK.finditer(fresh))
                     if m["body"] != n["body"]]
            out_of_date += [f"{document}: {name}" for name in stale]
        elif fresh != current:
            with open(path, "w") as f:
                f.write(fresh)
    if out_of_date:
        print(f"blocks out of date with their files: {', '.join(out_of_date)}; run python -m studies.report",
              file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
