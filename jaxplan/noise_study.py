"""`python -m jaxplan.noise_study`: every method on the same episodes at each sensing level.

    python -m jaxplan.noise_study --policy runs/mixture-pqn-sensing --out results/noise
    python -m jaxplan.noise_study --split test --policy runs/mixture-pqn-sensing --out results/noise-test

At level "none" the planners read the true state (the README's comparison); at every noisy
level of `jaxplan.sensing.LEVELS` they read the tracks of their tuned alpha-beta tracker
(`jaxplan.tracking.TUNED`, chosen on validation), never the truth. A learned policy reads its
image, drawn from the detector's reports. The episodes of a scenario are the same at every level
and for every method (the detector draws from keys of its own), so the levels differ only in what
is sensed. A test-split run is logged before it starts, as `jaxplan.evaluate` does. Writes
results.json (per level, method and scenario `jaxplan.evaluation.summarise`'s figures),
results.md and success_vs_noise.png to --out.
"""

from __future__ import annotations

import json
import os
import sys
import time

from jaxplan import evaluate, planners, provenance, sensing, splits
from jaxplan.cli import OneLineParser

PLANNER_NAMES = ("potential_field", "vortex_field", "velocity_obstacle", "dynamic_window")
"""The planners that avoid obstacles (the reference follower does not look at them)."""


def methods_at(level: str, specs: list[str], learned: dict[str, evaluate.Method]) -> list[evaluate.Method]:
    out = []
    for spec in specs:
        if spec in planners.PLANNERS:
            out.append(evaluate.planner_method(spec) if level == "none" else evaluate.tracked_planner_method(spec,
                                                                                                          level))
        else:
            out.append(learned[spec])
    return out


def markdown(results: dict) -> str:
    """A table per level: success [95% CI] per scenario, mean deviation over scenarios."""
    lines = [f"{evaluate.describe_split(results)}; levels: "
             + "; ".join(f"{level} {values or 'no noise'}" for level, values in results["levels"].items()) + ".", ""]
    for level, methods in results["results"].items():
        lines += [f"### sensing: {level}", "",
                  "| method | reads | " + " | ".join(results["scenarios"]) + " | mean deviation m |",
                  "|" + "---|" * (3 + len(results["scenarios"]))]
        for label, entry in methods.items():
            cells = []
            for scenario in results["scenarios"]:
                r = entry["scenarios"][scenario]
                cells.append(f"{100 * r['success_rate']:.1f} [{100 * r['success_ci95'][0]:.1f}, "
                             f"{100 * r['success_ci95'][1]:.1f}]")
            deviation = sum(entry["scenarios"][s]["deviation_mean_m"] for s in results["scenarios"]) / len(cells)
            lines.append(f"| {label} | {entry['reads']} | " + " | ".join(cells) + f" | {deviation:.2f} |")
        lines.append("")
    return "\n".join(lines)


def plot(results: dict, path: str) -> None:
    """Success against sensing level, a panel per scenario, a line per method with its 95% interval."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    levels, scenarios = list(results["results"]), results["scenarios"]
    columns = 4
    rows = -(-len(scenarios) // columns)
    figure, axes = plt.subplots(rows, columns, figsize=(4 * columns, 3.2 * rows), sharey=True, squeeze=False)
    labels = list(results["results"][levels[0]])
    for index, scenario in enumerate(scenarios):
        ax = axes[index // columns][index % columns]
        for label in labels:
            rates = [results["results"][level][label]["scenarios"][scenario] for level in levels]
            mid = [100 * r["success_rate"] for r in rates]
            low = [m - 100 * r["success_ci95"][0] for m, r in zip(mid, rates)]
            high = [100 * r["success_ci95"][1] - m for m, r in zip(mid, rates)]
            ax.errorbar(range(len(levels)), mid, yerr=[low, high], marker="o", capsize=3, label=label)
        ax.set_title(scenario)
        ax.set_xticks(range(len(levels)), levels)
        ax.set_ylim(0, 102)
        ax.grid(alpha=0.3)
    for index in range(len(scenarios), rows * columns):
        axes[index // columns][index % columns].axis("off")
    axes[0][0].set_ylabel("success %")
    figure.legend(*axes[0][0].get_legend_handles_labels(), loc="lower right", fontsize=8)
    figure.suptitle(f"success against sensing noise ({evaluate.describe_split(results)})")
    figure.tight_layout()
    figure.savefig(path, dpi=110)
    plt.close(figure)


def build_parser() -> OneLineParser:
    parser = OneLineParser(prog="python -m jaxplan.noise_study", description=__doc__.splitlines()[0])
    parser.add_argument("--policy", action="append", default=[],
                        help="a run folder, or a planner; default: every avoiding planner (repeat to add runs)")
    parser.add_argument("--levels", default=",".join(sensing.LEVELS), help="comma-separated sensing levels")
    parser.add_argument("--split", choices=splits.EVALUATION_SPLITS, default="validation")
    parser.add_argument("--test-log", default=evaluate.TEST_LOG)
    parser.add_argument("--scenarios", default="all", help=f"comma-separated, or all ({', '.join(evaluate.SUITE)})")
    parser.add_argument("--episodes", type=int, default=200, help="episodes per scenario and level")
    parser.add_argument("--seed-index", type=int, default=0)
    parser.add_argument("--out", default="results/noise")
    return parser


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    try:
        levels = args.levels.split(",")
        for level in levels:
            sensing.level_overrides(level)
        suite = list(evaluate.SUITE) if args.scenarios == "all" else args.scenarios.split(",")
        unknown = [s for s in suite if s not in evaluate.SUITE]
        if unknown:
            raise ValueError(f"--scenarios: unknown {unknown}; allowed: {', '.join(evaluate.SUITE)}")
        if args.episodes < 2:
            raise ValueError(f"--episodes must be >= 2, got {args.episodes}")
        runs = [spec for spec in args.policy if spec not in planners.PLANNERS]
        specs = runs + ([p for p in args.policy if p in planners.PLANNERS] or list(PLANNER_NAMES))
        learned = {spec: evaluate.parse_policy(spec, args.seed_index) for spec in runs}
        os.makedirs(args.out, exist_ok=True)
        if args.split == "test":
            evaluate.log_test_look(args.test_log, methods_at(levels[-1], specs, learned), suite, args.episodes,
                                   args.out)
    except (ValueError, OSError, json.JSONDecodeError) as error:
        sys.stderr.write(f"error: {error}\n")
        return 2
    results = {"split": args.split, "seed": splits.SPLITS[args.split], "episodes": args.episodes, "scenarios": suite,
               "levels": {level: sensing.LEVELS[level] for level in levels}, "max_sensing_latency": sensing.MAX_LATENCY,
               "results": {}, "provenance": provenance.provenance()}
    if args.split == "test":
        results["test_seed"] = splits.TEST_SEED
    for level in levels:
        overrides = sensing.level_overrides(level)
        results["results"][level] = {}
        for method in methods_at(level, specs, learned):
            entry = {"reads": method.reads, "source": method.source, "scenarios": {}}
            for scenario in suite:
                started = time.perf_counter()
                r = evaluate.evaluate_scenario(method, scenario, args.episodes, args.split, overrides)
                entry["scenarios"][scenario] = r
                print(f"{level} {method.label} {scenario}: success {r['success_rate']:.3f} "
                      f"({time.perf_counter() - started:.0f} s)", file=sys.stderr, flush=True)
            results["results"][level][method.label] = entry
        with open(os.path.join(args.out, "results.json"), "w") as f:
            json.dump(results, f, indent=1)
    with open(os.path.join(args.out, "results.md"), "w") as f:
        f.write(markdown(results))
    plot(results, os.path.join(args.out, "success_vs_noise.png"))
    print(markdown(results))
    return 0


if __name__ == "__main__":
    sys.exit(main())
