"""`python -m studies.final_look.look`: the sealed final look its plan describes, taken once.

    cd studies/final_look && make look

The plan (`plan.json`, committed before the look) names the learned policies by run and member (each
at the plan's levels, or at those its entry names), the planners (at every level), the scenarios, the
sensing levels, the episodes per cell, the rule that words each comparison, and this command. The
episodes' root is derived from the commit that last changed the plan (`jaxplan.evaluation.splits.sealed_root`),
so no one can have seen them before the plan was fixed.

The look refuses to start while the plan has uncommitted changes, and refuses a finished look of this
plan: it runs once. Its line goes into the test log (written whole, atomically) before it plays an episode,
with the code's commit and a digest of every policy's parameters. Every cell (method, scenario, level) is
written to results.json as soon as it is played, so a look cut short continues where it stopped, on the
same episodes, and only with the code and parameters its log line pinned. It never overwrites another
look's record, and never continues a look its log does not hold. At the end each learned member is worded
against every planner at each level and scenario, paired over the same episodes, the strictest comparison
deciding (`jaxplan.evaluation.comparison`).
"""

from __future__ import annotations

import argparse
import hashlib
import json
import os
import subprocess
import sys
import time

import jax
import numpy as np

from jaxplan import provenance
from jaxplan.cli.common import OneLineParser, fail
from jaxplan.deploy import methods as method_specs
from jaxplan.evaluation import comparison, planners, splits, suite
from jaxplan.training.checkpoint import write_atomic  # every write atomic: a look cut short keeps its cells
from jaxplan.world import sensing
from studies.sensing import noise_study

PLAN = os.path.join("studies", "final_look", "plan.json")
OUT = os.path.join("studies", "final_look", "look")
PLAN_FIELDS = ("policies", "planners", "scenarios", "levels", "episodes", "rule", "command")


def read_plan(path: str) -> dict:
    """The plan, its fields checked: every one present, policies as {run, member}, names the study knows."""
    with open(path) as f:
        plan = json.load(f)
    missing = [name for name in PLAN_FIELDS if name not in plan]
    if missing:
        raise ValueError(f"{path}: the plan lacks {missing}")
    for i, policy in enumerate(plan["policies"]):
        if set(policy) - {"run", "member", "recipe", "levels"} or not isinstance(policy.get("member"), int):
            raise ValueError(f"{path}: policies[{i}] must be {{run, member (an index), recipe, levels (optional)}}, "
                             f"got {policy}")
    empty = [name for name in ("policies", "planners", "scenarios", "levels") if not plan[name]]
    if empty:
        raise ValueError(f"{path}: {empty} must not be empty")
    for i, policy in enumerate(plan["policies"]):
        levels = policy.setdefault("levels", plan["levels"])  # by default a policy plays at every level
        if (not isinstance(levels, list) or not levels or len(set(levels)) < len(levels)
                or set(levels) - set(plan["levels"])):
            raise ValueError(f"{path}: policies[{i}].levels must be a non-empty subset of the plan's levels "
                             f"{plan['levels']}, each once, got {levels!r}")
    named = [spec_of(p) for p in plan["policies"]]
    if len(set(named)) < len(named):
        raise ValueError(f"{path}: a policy is named twice ({sorted(n for n in set(named) if named.count(n) > 1)})")
    unknown = [p for p in plan["planners"] if p not in planners.PLANNERS]
    unknown += [s for s in plan["scenarios"] if s not in suite.SUITE]
    unknown += [level for level in plan["levels"] if level not in sensing.LEVELS]
    if unknown:
        raise ValueError(f"{path}: unknown planner, scenario or level {unknown}")
    if plan["rule"].get("margin") != comparison.MARGIN:
        raise ValueError(f"{path}: rule.margin must be the comparison's margin {comparison.MARGIN}, got "
                         f"{plan['rule'].get('margin')!r}")
    if not isinstance(plan["episodes"], int) or plan["episodes"] < 2:
        raise ValueError(f"{path}: episodes must be an integer >= 2, got {plan['episodes']!r}")
    return plan


def spec_of(policy: dict) -> str:
    """A plan entry's name in the look: `run#member`."""
    return f"{policy['run']}#{policy['member']}"


def plan_commit(path: str) -> str:
    """The commit that last changed the plan; ValueError while the plan differs from it (or was never committed)."""
    folder = os.path.dirname(os.path.abspath(path)) or "."
    git = lambda *args: subprocess.run(["git", *args], cwd=folder, capture_output=True, text=True)  # noqa: E731
    status = git("status", "--porcelain", "--", os.path.abspath(path))
    if status.returncode:
        raise ValueError(f"{path}: not in a git checkout ({status.stderr.strip()})")
    if status.stdout.strip():
        raise ValueError(f"{path} has uncommitted changes: commit the plan before the look")
    commit = git("log", "-1", "--format=%H", "--", os.path.abspath(path)).stdout.strip()
    if not commit:
        raise ValueError(f"{path} was never committed: commit the plan before the look")
    return commit


def _log_lines(log: str) -> list[dict]:
    if not os.path.isfile(log):
        return []
    with open(log) as f:
        return [json.loads(line) for line in f if line.strip()]


def _read_results(out: str) -> dict | None:
    path = os.path.join(out, "results.json")
    if not os.path.isfile(path):
        return None
    with open(path) as f:
        return json.load(f)


def _write_results(out: str, results: dict) -> None:
    os.makedirs(out, exist_ok=True)
    write_atomic(os.path.join(out, "results.json"), json.dumps(results, indent=1).encode())


def verdicts(results: dict) -> dict:
    """{level: {member label: {scenario: {word, planner, difference, low, high}}}}: each learned member
    against every planner of its level, paired over the same episodes, the strictest (lowest lower end) deciding."""
    out = {}
    for level, methods in results["results"].items():
        planner_labels = [label for label, m in methods.items() if "planner" in m["source"]]
        out[level] = {}
        for label, method in methods.items():
            if label in planner_labels:
                continue
            out[level][label] = {}
            for scenario in results["scenarios"]:
                planner, d = comparison.strictest(method["scenarios"][scenario],
                                                  {p: methods[p]["scenarios"][scenario] for p in planner_labels})
                out[level][label][scenario] = {"word": d.word, "planner": planner, "difference": d.difference,
                                               "low": d.low, "high": d.high, "paired": d.paired}
    return out


def fingerprints(learned: dict) -> dict[str, str]:
    """{label: SHA-256 of the policy's parameters}: what the look plays, pinned in its log line."""
    out = {}
    for method in learned.values():
        digest = hashlib.sha256()
        for leaf in jax.tree.leaves(method.policy_params):
            digest.update(np.asarray(leaf).tobytes())
        out[method.label] = digest.hexdigest()
    return out


def _log_line(log: str, commit: str) -> dict | None:
    return next((line for line in _log_lines(log) if line.get("sealed_plan_commit") == commit), None)


def _append_atomically(log: str, entry: dict) -> None:
    """The log with `entry` added, written whole and atomically: a crash leaves the old log or the new one."""
    old = b""
    if os.path.isfile(log):
        with open(log, "rb") as f:
            old = f.read()
    if old and not old.endswith(b"\n"):
        old += b"\n"
    os.makedirs(os.path.dirname(log) or ".", exist_ok=True)
    write_atomic(log, old + (json.dumps(entry) + "\n").encode())


def look(plan_path: str, out: str, log: str) -> dict:
    """Take (or continue) the look; returns its results."""
    plan = read_plan(plan_path)
    commit = plan_commit(plan_path)
    split = splits.SEALED + commit
    results = _read_results(out)
    if results is not None and results.get("split") != split:
        raise ValueError(f"{out} holds the record of another look ({results.get('split')}): a look never overwrites "
                         "another's record")
    line = _log_line(log, commit)
    if results is not None and line is None:
        raise ValueError(f"{out} holds this plan's look but {log} has no line for it: continue it with the log "
                         "that recorded it")
    if results is not None and results.get("complete"):
        raise ValueError(f"the sealed look of plan {commit[:10]} already ran ({out}/results.json): a sealed look "
                         "runs once")
    learned = {spec_of(p): method_specs.parse_policy(p["run"], p["member"]) for p in plan["policies"]}
    # Where each method plays: a learned policy at the levels its entry names (read_plan fills in all the plan's),
    # a planner at every level.
    levels_of = {spec_of(p): p["levels"] for p in plan["policies"]} | dict.fromkeys(plan["planners"], plan["levels"])
    labels = [m.label for m in learned.values()] + plan["planners"]
    if len(set(labels)) < len(labels):
        raise ValueError(f"{plan_path}: two policies share a label ({sorted(labels)}): name their runs apart")
    code, pinned = provenance.commit(), fingerprints(learned)
    if line is None:  # the look starts: on record before any episode is played
        line = {"date": provenance.provenance()["date"], **code, "sealed_plan_commit": commit,
                "test_seed": splits.sealed_root(commit), "episodes": plan["episodes"], "scenarios": plan["scenarios"],
                "levels": plan["levels"], "out": out, "params_sha256": pinned,
                "policies": [{"label": m.label, **m.source} for m in learned.values()] + plan["planners"]}
        _append_atomically(log, line)
    elif (line.get("commit"), line.get("params_sha256")) != (code.get("commit"), pinned):
        raise ValueError(f"the look of plan {commit[:10]} started at commit {str(line.get('commit'))[:10]} with other "
                         "parameters or code than now: a look continues only on what it started with")
    if results is None:  # nothing was played yet (or the look stopped before its first cell was written)
        results = {"split": split, "seed": splits.sealed_root(commit), "plan_commit": commit,
                   "episodes": plan["episodes"], "scenarios": plan["scenarios"],
                   "levels": {level: sensing.LEVELS[level] for level in plan["levels"]},
                   "max_sensing_latency": sensing.MAX_LATENCY, "complete": False,
                   "results": {level: {} for level in plan["levels"]}, "provenance": provenance.provenance()}
        _write_results(out, results)
    for spec in [*learned, *plan["planners"]]:
        label = spec if spec in planners.PLANNERS else learned[spec].label
        levels = levels_of[spec]
        for scenario in plan["scenarios"]:
            if all(scenario in results["results"][level].get(label, {}).get("scenarios", {}) for level in levels):
                continue  # played before the look was cut short
            started = time.perf_counter()
            by_level, reads = noise_study.study_scenario(spec, learned, scenario, levels, plan["episodes"], split)
            for level, summary in by_level.items():
                entry = results["results"][level].setdefault(
                    label, {"reads": reads[level], "source": noise_study._source(spec, level, learned),
                            "scenarios": {}})
                entry["scenarios"][scenario] = summary
            _write_results(out, results)
            print(f"{label} {scenario}: success " + ", ".join(f"{level} {r['success_rate']:.3f}"
                                                             for level, r in by_level.items())
                  + f" ({time.perf_counter() - started:.0f} s)", file=sys.stderr, flush=True)
    results["verdicts"] = verdicts(results)
    write_atomic(os.path.join(out, "results.md"), noise_study.markdown(results).encode())
    results["complete"] = True  # last: a look stopped before this point continues, and writes both again
    _write_results(out, results)
    return results


def build_parser() -> argparse.ArgumentParser:
    parser = OneLineParser(prog="python -m studies.final_look.look", description=__doc__.splitlines()[0])
    parser.add_argument("--plan", default=PLAN)
    parser.add_argument("--out", default=OUT)
    parser.add_argument("--test-log", default=noise_study.TEST_LOG)
    return parser


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    try:
        results = look(args.plan, args.out, args.test_log)
    except (ValueError, OSError, json.JSONDecodeError) as error:
        return fail(error)
    words = [cell["word"] for level in results["verdicts"].values() for member in level.values()
             for cell in member.values()]
    print(f"sealed look of plan {results['plan_commit'][:10]}: {len(words)} comparisons, "
          + ", ".join(f"{words.count(w)} {w}" for w in ("better", "as good", "behind")) + f"; {args.out}/results.json")
    return 0


if __name__ == "__main__":
    sys.exit(main())
