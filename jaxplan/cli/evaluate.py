"""`jaxplan evaluate`: trained policies and classical planners on the same held-out episodes.

`python -m jaxplan.evaluate` is the same program.


    jaxplan evaluate --policy pretrained:mixture-clean --policy velocity_obstacle --video 2 --out results/try
    jaxplan evaluate --policy runs/mixture --policy velocity_obstacle --out results/
    jaxplan evaluate --policy runs/mixture-pqn --seed-index all --out results/seeds
    jaxplan evaluate --split test --policy runs/mixture --out results/final
    jaxplan evaluate --compare results/a/results.json results/b/results.json --out results/both

A policy is a run folder of `python -m jaxplan.train` (its latest save, greedy), `pretrained:NAME`
(`jaxplan.deploy.pretrained`) or a planner name from `jaxplan.evaluation.planners.PLANNERS`
(`jaxplan.deploy.methods`). A learned policy is labelled by its algorithm and folder (`dqn:mixture`),
with `/seedN` for a member of a multi-seed run. Every method sees the same episodes of each scenario:
the validation split unless `--split test` is given (`jaxplan.evaluation.splits`). A test-split run
appends a line to the test log (`--test-log`) before it starts, so every look at the test split is on
record. Writes results.json and results.md to --out; the deterministic head-on cases are reported
apart, one episode each, pass or fail.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time

from jaxplan import provenance
from jaxplan.cli.common import OneLineParser, add_member_argument, fail
from jaxplan.deploy import pretrained
from jaxplan.deploy.methods import parse_policies
from jaxplan.evaluation import planners, splits
from jaxplan.evaluation.suite import (
    SUITE,
    VIDEO_CANDIDATES,
    evaluate_scenario,
    head_on_grid,
    log_test_look,
    markdown,
    merge,
    parse_scenarios,
    write_results,
    write_videos,
)

TEST_LOG = "test_split_log.jsonl"  # in the folder the command runs in; a study names its own log


def build_parser() -> argparse.ArgumentParser:
    parser = OneLineParser(prog="jaxplan evaluate", description=__doc__.splitlines()[0])
    parser.add_argument("--policy", action="append", default=[],
                        help=f"a run folder, pretrained:NAME ({', '.join(pretrained.NAMES)}) or a planner "
                             f"({', '.join(planners.PLANNERS)}); repeat to compare")
    parser.add_argument("--split", choices=splits.EVALUATION_SPLITS, default="validation",
                        help="which held-out episodes; 'test' is for final reports and is logged (--test-log)")
    parser.add_argument("--test-log", default=TEST_LOG, help="where a test-split run records itself")
    parser.add_argument("--scenarios", default="all", help=f"comma-separated, or all ({', '.join(SUITE)})")
    parser.add_argument("--episodes", type=int, default=500, help="episodes per scenario (default 500)")
    add_member_argument(parser)
    parser.add_argument("--conv-impl", choices=("auto", "patches", "xla"), default=None,
                        help="evaluate run folders with this convolution (default: the run's own)")
    parser.add_argument("--compute-dtype", choices=("auto", "float32", "bfloat16"), default=None,
                        help="evaluate run folders in this compute dtype (default: the run's own)")
    parser.add_argument("--video", type=int, default=0, metavar="N",
                        help=f"write N GIFs per scenario and method, chosen among the first "
                             f"min(--episodes, {VIDEO_CANDIDATES}) episodes")
    parser.add_argument("--compare", nargs="+", metavar="RESULTS_JSON", help="merge earlier results side by side")
    parser.add_argument("--out", default="results", help="folder for results.json, results.md and videos")
    return parser


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    try:
        if args.compare:
            merged = merge(args.compare)
            write_results(merged, args.out)
            print(markdown(merged))
            return 0
        if not args.policy:
            raise ValueError("give at least one --policy (or --compare)")
        if args.episodes < 1:
            raise ValueError(f"--episodes must be >= 1, got {args.episodes}")
        if not 0 <= args.video <= min(args.episodes, VIDEO_CANDIDATES):
            raise ValueError(f"--video must be in [0, min(--episodes, {VIDEO_CANDIDATES}) = "
                             f"{min(args.episodes, VIDEO_CANDIDATES)}] (episodes filmed are among those counted), "
                             f"got {args.video}")
        suite = parse_scenarios(args.scenarios)
        network = {k: v for k, v in (("conv_impl", args.conv_impl), ("compute_dtype", args.compute_dtype)) if v}
        methods = [m for spec in args.policy for m in parse_policies(spec, args.seed_index, **network)]
        labels = [m.label for m in methods]
        repeated = sorted({label for label in labels if labels.count(label) > 1})
        if repeated:
            raise ValueError(f"--policy: {', '.join(repeated)} given more than once (each label is one column)")
        for method in methods:  # which save each learned policy plays: its run's newest complete step
            if "env_steps" in method.source:
                print(f"{method.label}: {method.source['run_dir']} at env step {method.source['env_steps']:,}",
                      file=sys.stderr)
        os.makedirs(args.out, exist_ok=True)
        if args.split == "test":
            log_test_look(args.test_log, methods, suite, args.episodes, args.out)
    except (ValueError, OSError, json.JSONDecodeError) as error:
        return fail(error)
    results = {"split": args.split, "seed": splits.SPLITS[args.split], "episodes": args.episodes,
               "scenarios": suite, "methods": {}, "provenance": provenance.provenance()}
    if args.split == "test":
        results["test_seed"] = splits.TEST_SEED
    candidates = min(args.episodes, VIDEO_CANDIDATES)
    for method in methods:
        entry = {"reads": method.reads, "source": method.source, "scenarios": {}}
        for scenario in suite:
            started = time.perf_counter()
            entry["scenarios"][scenario] = evaluate_scenario(method, scenario, args.episodes, args.split)
            r = entry["scenarios"][scenario]
            print(f"{method.label} {scenario}: success {r['success_rate']:.3f} collision {r['collision_rate']:.3f} "
                  f"({time.perf_counter() - started:.0f} s)", file=sys.stderr)
            if args.video:
                entry.setdefault("videos", []).extend(
                    write_videos(method, scenario, args.split, args.video, candidates, args.out))
        entry["head_on_grid"] = head_on_grid(method)
        results["methods"][method.label] = entry
        write_results(results, args.out)
    print(markdown(results))
    return 0


if __name__ == "__main__":
    sys.exit(main())
