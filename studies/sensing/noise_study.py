"""`python -m studies.sensing.noise_study`: every method on the same episodes at each sensing level.

    python -m studies.sensing.noise_study --policy runs/mixture-pqn-sensing --out results/noise
    python -m studies.sensing.noise_study --split test --policy runs/mixture-pqn-sensing --out results/noise-test

At level "none" the planners read the true state (the README's comparison); at every noisy
level of `jaxplan.world.sensing.LEVELS` they read the tracks of their tuned alpha-beta tracker
(`jaxplan.evaluation.perception.TUNED`, chosen on validation), never the truth. A learned policy reads its
image, drawn from the detector's reports (or, for a run trained with `sensing_tracker` 1, from its world's
own tracker, at every level "none" included); with `--tracks` each learned policy of the first kind also
plays a second column, "+tracks", whose image is drawn from an alpha-beta tracker's tracks at the noisy levels
(`jaxplan.evaluation.perception`, the tracker's DEFAULT_GAINS unless `--tracker` names others) and from
the truth at "none", as the planners read it. The episodes of a scenario are the same at every level
and for every method (the detector draws from keys of its own), so the levels differ only in what
is sensed. A run of several seeds plays its member chosen on validation (`--seed-index chosen`, the
default: the highest mean success in the run's own eval.json), or every member (`--seed-index all`).
A test-split run is logged before it starts, as `jaxplan.evaluate` does. Writes results.json (per level,
method and scenario `jaxplan.evaluation.rollouts.summarise`'s figures), results.md and success_vs_noise.png
to --out.
"""

from __future__ import annotations

import argparse
import functools
import json
import os
import sys
import time

import jax

from jaxplan import provenance
from jaxplan.cli.common import CHOSEN, ENSEMBLE, OneLineParser, add_member_argument, fail
from jaxplan.deploy import methods as method_specs
from jaxplan.evaluation import perception, planners, rollouts, splits
from jaxplan.evaluation import suite as comparison
from jaxplan.evaluation.tuning import stack_points
from jaxplan.world import sensing
from jaxplan.world.registry import make

TEST_LOG = os.path.join("docs", "test_split_log.jsonl")  # the project's record of every test look
PLANNER_NAMES = ("potential_field", "vortex_field", "velocity_obstacle", "dynamic_window")
"""The planners that avoid obstacles (the reference follower does not look at them)."""
GAIN_NAMES = ("alpha", "beta", "gate", "confirm_hits")
TRACKS_SUFFIX = "+tracks"
"""A learned spec ending in this plays on the image of its tracks (`--tracks`)."""


def _gains(name: str, levels: list[str]) -> dict[str, jax.Array]:
    """Planner `name`'s tuned tracker gains at each level, stacked (the tracker's defaults where untuned)."""
    return stack_points([perception.gains_for(name, level) for level in levels])


def _per_level(stats: rollouts.EpisodeStats, levels: list[str], dt: float) -> dict[str, dict]:
    """The summary of each level's slice of stats stacked over `levels`."""
    return {level: rollouts.summarise(jax.tree.map(lambda x, i=index: x[i], stats), dt)
            for index, level in enumerate(levels)}


def study_scenario(spec: str, learned: dict[str, comparison.Method], scenario: str, levels: list[str], episodes: int,
                   split: str, tracker_gains: dict[str, dict[str, float]] | None = None
                   ) -> tuple[dict[str, dict], dict[str, str]]:
    """({level: summary}, {level: what the method reads}) of one method on one scenario, every noisy level
    in one vmapped program (and, for a planner, its true-state run at "none" apart). A +tracks spec reads the
    tracks of an alpha-beta tracker with `tracker_gains[level]` (perception.DEFAULT_GAINS for what it omits)."""
    env, base = make(scenario, max_sensing_latency=sensing.MAX_LATENCY)
    key = splits.scenario_key(split, scenario)
    results, reads = {}, {}
    if spec in planners.PLANNERS:
        if "none" in levels:
            results["none"] = comparison.evaluate_scenario(comparison.planner_method(spec), scenario, episodes, split,
                                                         speed=False)
            reads["none"] = "true state"
        noisy = [level for level in levels if level != "none"]
        planner = planners.PLANNERS[spec]

        def run(level_values, gains):
            params = base.replace(**level_values)
            policy = planners.tracked_planner_policy(planner, params, perception.make_alpha_beta(**gains))
            return rollouts.rollout(env, params, policy, key, episodes)

        if noisy:
            stats = jax.jit(jax.vmap(run))(sensing.stacked_levels(noisy), _gains(spec, noisy))
            results.update(_per_level(stats, noisy, float(base.dt)))
            reads.update(dict.fromkeys(noisy, "tracked detections"))
    else:
        method = learned[spec.removesuffix(TRACKS_SUFFIX)]
        env, base = comparison.make_for(method, scenario, max_sensing_latency=sensing.MAX_LATENCY)
        tracks_levels = levels_through_tracks(spec, levels)
        raw = [level for level in levels if level not in tracks_levels]

        def run(policy_params, level_values, gains, through_tracks: bool):
            params = base.replace(**level_values)
            policy = method.make_policy(policy_params, params)
            if through_tracks:
                policy = perception.tracked_image_policy(policy, env.observe, params,
                                                            perception.make_alpha_beta(**gains))
            return rollouts.rollout(env, params, policy, key, episodes)

        for chosen, through_tracks in ((raw, False), (tracks_levels, True)):
            if chosen:
                gains = stack_points([_learned_gains(tracker_gains, level) for level in chosen])
                stats = jax.jit(jax.vmap(functools.partial(run, through_tracks=through_tracks),
                                         in_axes=(None, 0, 0)))(method.policy_params, sensing.stacked_levels(chosen),
                                                                gains)
                results.update(_per_level(stats, chosen, float(base.dt)))
                tracked = through_tracks or comparison.reads_tracks(method)
                drawn_from = " of the tracks" if tracked else " of the reports"
                reads.update(dict.fromkeys(chosen, method.reads + drawn_from))
    return {level: results[level] for level in levels}, reads


def levels_through_tracks(spec: str, levels: list[str]) -> list[str]:
    """The levels at which learned `spec` reads the image of its tracks: every noisy one for a +tracks spec (at
    "none" it reads the truth, as the planners do: a tracker adds nothing to perfect fixes), none otherwise."""
    return [level for level in levels if spec.endswith(TRACKS_SUFFIX) and level != "none"]


def _learned_gains(tracker_gains: dict[str, dict[str, float]] | None, level: str) -> dict[str, float]:
    """A learned policy's tracker gains at `level`: the defaults, unless `--tracker` or `--tracker-from` name others."""
    return {**perception.DEFAULT_GAINS, **(tracker_gains or {}).get(level, {})}


def _tracker_choices(paths: list[str], labels: list[str]) -> dict[str, dict[str, float]]:
    """{level: gains} from `studies.sensing.tune_learned_tracker` records, each for one of the learned `labels`, on
    validation, one record a level."""
    choices = {}
    for path in paths:
        with open(path) as f:
            record = json.load(f)
        if record.get("split") != "validation" or "chosen" not in record or "level" not in record:
            raise ValueError(f"--tracker-from: {path} is not a tune_learned_tracker record on validation")
        if record.get("method") not in labels:
            raise ValueError(f"--tracker-from: {path} tuned {record.get('method')!r}, which this study does not play "
                             f"(its learned policies: {', '.join(labels) or 'none'})")
        if record["level"] in choices:
            raise ValueError(f"--tracker-from: two records for level {record['level']!r}")
        choices[record["level"]] = {k: float(v) for k, v in record["chosen"].items()}
    return choices


def _tracker_gains(text: str) -> dict[str, float]:
    """`--tracker`'s "alpha=0.4,beta=0.1": the learned policies' tracker gains, checked by make_alpha_beta."""
    gains = {}
    for item in filter(None, text.split(",")):
        name, _, value = item.partition("=")
        if name not in GAIN_NAMES:
            raise argparse.ArgumentTypeError(f"unknown tracker gain {name!r}; allowed: {', '.join(GAIN_NAMES)}")
        try:
            gains[name] = float(value)
        except ValueError:
            raise argparse.ArgumentTypeError(f"tracker gain {name} must be a number, got {value!r}") from None
    try:
        perception.make_alpha_beta(**gains)
    except ValueError as error:
        raise argparse.ArgumentTypeError(str(error)) from None
    return gains


def _source(spec: str, level: str, learned: dict[str, comparison.Method],
            tracker_gains: dict[str, dict[str, float]] | None = None) -> dict:
    if spec.endswith(TRACKS_SUFFIX):
        source = dict(learned[spec.removesuffix(TRACKS_SUFFIX)].source)
        if level != "none":
            source["tracker"] = _learned_gains(tracker_gains, level)
        return source
    if spec not in planners.PLANNERS:
        return learned[spec].source
    source = {"planner": spec, "parameters": planners.TUNED.get(spec, {})}
    if level != "none":
        source["tracker"] = perception.gains_for(spec, level)
    return source


def _label(spec: str, learned: dict[str, comparison.Method]) -> str:
    if spec in planners.PLANNERS:
        return spec
    run = spec.removesuffix(TRACKS_SUFFIX)
    return learned[run].label + ("" if run == spec else TRACKS_SUFFIX)


def markdown(results: dict) -> str:
    """A table per level: success [95% CI] per scenario, mean deviation over scenarios."""
    lines = [f"{comparison.describe_split(results)}; levels: "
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
    figure.suptitle(f"success against sensing noise ({comparison.describe_split(results)})")
    figure.tight_layout()
    figure.savefig(path, dpi=110)
    plt.close(figure)


def _member_index(run_dir: str, member: int | str) -> int | str:
    """`--seed-index` for one run: "chosen" reads the run's end-of-run validation check, never the test split."""
    if not os.path.isfile(os.path.join(run_dir, "config.json")):
        return 0 if member == "chosen" else member  # not a run folder: method_specs.parse_policy says so
    return method_specs.resolve_member(run_dir, member)


def build_parser() -> OneLineParser:
    parser = OneLineParser(prog="python -m studies.sensing.noise_study", description=__doc__.splitlines()[0])
    parser.add_argument("--policy", action="append", default=[],
                        help="a run folder, or a planner; default: every avoiding planner (repeat to add runs)")
    parser.add_argument("--levels", default=",".join(sensing.LEVELS), help="comma-separated sensing levels")
    parser.add_argument("--split", choices=splits.EVALUATION_SPLITS, default="validation")
    parser.add_argument("--test-log", default=TEST_LOG)
    parser.add_argument("--scenarios", default="all", help=f"comma-separated, or all ({', '.join(comparison.SUITE)})")
    parser.add_argument("--episodes", type=int, default=200, help="episodes per scenario and level")
    add_member_argument(parser, allowed=(CHOSEN, ENSEMBLE, "all"), default=CHOSEN)
    parser.add_argument("--tracks", action="store_true",
                        help="also play each learned policy on the image of an alpha-beta tracker's tracks")
    parser.add_argument("--tracker", type=_tracker_gains, default={},
                        help="the learned policies' tracker gains for --tracks, e.g. alpha=0.4,beta=0.1 (default: "
                             + ", ".join(f"{k} {v}" for k, v in perception.DEFAULT_GAINS.items()) + "), at every level")
    parser.add_argument("--tracker-from", action="append", default=[], metavar="FILE",
                        help="a studies.sensing.tune_learned_tracker record: its chosen gains at its level, over "
                             "--tracker's "
                             "(repeat for more levels)")
    parser.add_argument("--out", default="results/noise")
    return parser


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    try:
        levels = args.levels.split(",")
        for level in levels:
            sensing.level_overrides(level)
        suite = comparison.parse_scenarios(args.scenarios)
        if args.episodes < 2:
            raise ValueError(f"--episodes must be >= 2, got {args.episodes}")
        runs = [spec for spec in args.policy if spec not in planners.PLANNERS]
        if args.seed_index == "all":  # every member its own column, keyed RUN#INDEX
            learned = {f"{spec}#{i}": m for spec in runs
                       for i, m in enumerate(method_specs.parse_policies(spec, "all"))}
            runs = list(learned)
        else:
            learned = {spec: method_specs.parse_policy(spec, _member_index(spec, args.seed_index)) for spec in runs}
        labels = [m.label for m in learned.values()]
        if len(set(labels)) < len(labels):
            raise ValueError(f"--policy: two policies share a label ({sorted(labels)}): name their run folders apart")
        chosen_gains = _tracker_choices(args.tracker_from, labels)
        gains = {level: {**args.tracker, **chosen_gains.get(level, {})} for level in levels}
        # A run trained on its world's own tracks reads them in its own column; a second tracker would filter twice.
        if args.tracks:
            runs += [spec + TRACKS_SUFFIX for spec in runs if not comparison.reads_tracks(learned[spec])]
        specs = runs + ([p for p in args.policy if p in planners.PLANNERS] or list(PLANNER_NAMES))
        os.makedirs(args.out, exist_ok=True)
        if args.split == "test":
            looked = [comparison.Method(_label(spec, learned), "", None, None,
                                      _source(spec, levels[-1], learned, gains)) for spec in specs]
            comparison.log_test_look(args.test_log, looked, suite, args.episodes, args.out)
    except (ValueError, OSError, json.JSONDecodeError) as error:
        return fail(error)
    results = {"split": args.split, "seed": splits.SPLITS[args.split], "episodes": args.episodes, "scenarios": suite,
               "levels": {level: sensing.LEVELS[level] for level in levels}, "max_sensing_latency": sensing.MAX_LATENCY,
               "results": {}, "provenance": provenance.provenance()}
    if args.split == "test":
        results["test_seed"] = splits.TEST_SEED
    results["results"] = {level: {} for level in levels}
    for spec in specs:
        label = _label(spec, learned)
        for level in levels:
            results["results"][level][label] = {"reads": None, "source": _source(spec, level, learned, gains),
                                                "scenarios": {}}
        for scenario in suite:
            started = time.perf_counter()
            by_level, reads = study_scenario(spec, learned, scenario, levels, args.episodes, args.split,
                                             gains)
            for level, summary in by_level.items():
                results["results"][level][label]["scenarios"][scenario] = summary
                results["results"][level][label]["reads"] = reads[level]
            print(f"{label} {scenario}: success " + ", ".join(f"{level} {r['success_rate']:.3f}"
                                                             for level, r in by_level.items())
                  + f" ({time.perf_counter() - started:.0f} s)", file=sys.stderr, flush=True)
        with open(os.path.join(args.out, "results.json"), "w") as f:
            json.dump(results, f, indent=1)
    with open(os.path.join(args.out, "results.md"), "w") as f:
        f.write(markdown(results))
    plot(results, os.path.join(args.out, "success_vs_noise.png"))
    print(markdown(results))
    return 0


if __name__ == "__main__":
    sys.exit(main())
