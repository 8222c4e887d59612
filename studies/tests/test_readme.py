"""The README, the docs and the studies' READMEs: the custom-environment example runs exactly as printed, and
their figures equal their files."""

import pathlib
import re

import jax
import numpy as np
import pytest

ROOT = pathlib.Path(__file__).resolve().parent.parent.parent
README = ROOT / "README.md"
PLANNERS = "studies/planners/README.md"
SENSING = "studies/sensing/README.md"
# Every document that holds prose moved out of the README (and the README itself).
PROSE = ("README.md", "docs/environment.md", "docs/training.md", "docs/evaluation.md", "docs/sensing.md",
         "docs/compatibility.md", "docs/reliability.md", "docs/performance.md", "docs/layout.md", PLANNERS, SENSING,
         "studies/recipe/README.md", "studies/final_look/README.md")


def document(path: str) -> str:
    """The text of a document of the repository, by its path from the root."""
    return (ROOT / path).read_text()


def _whole(rate: float) -> str:
    """A rate (0 to 1) as the README's prose writes it: whole percent, halves rounded up."""
    return f"{int(np.floor(round(100 * rate, 1) + 0.5))}"


def _example() -> str:
    text = document("docs/environment.md")
    match = re.search(r"<!-- custom-env -->\s*```python\n(.*?)```", text, re.S)
    assert match, "docs/environment.md lost its custom-environment example"
    return match.group(1)


def test_custom_environment_example_runs():
    code = _example()
    assert len(code.strip().splitlines()) < 40
    namespace: dict = {}
    exec(compile(code, "docs/environment.md", "exec"), namespace)
    obs, state, reward = namespace["obs"], namespace["state"], namespace["reward"]
    assert obs.shape == (2 + 2 * 2,) and obs.dtype == np.float32
    assert np.isfinite(reward)
    # The pursuers moved toward the robot, at obstacle_speed_min for one step.
    params = namespace["env"].default_params
    start = namespace["first_state"]
    before = np.linalg.norm(start.obstacle_pos - start.robot_pos, axis=-1)
    after = np.linalg.norm(state.obstacle_pos - start.robot_pos, axis=-1)
    np.testing.assert_allclose(before - after, params.obstacle_speed_min * params.dt, atol=1e-5)
    assert namespace["batch_reward"].shape == (4,)
    env, keys, states = namespace["env"], namespace["keys"], namespace["states"]
    vmapped = jax.vmap(env.step)(keys, states, np.zeros(4, np.int32))[2]
    np.testing.assert_allclose(namespace["batch_reward"], vmapped, atol=1e-5)


def test_generated_blocks_equal_their_files():
    from studies import report

    names = []
    for document in report.DOCUMENTS:
        text = (ROOT / document).read_text()
        names += [m["name"] for m in report.BLOCK.finditer(text)]
        fresh = report.regenerate(text)
        for old, new in zip(report.BLOCK.finditer(text), report.BLOCK.finditer(fresh)):
            assert old["body"] == new["body"], f"{document} block {old['name']} differs from its file: make readme"
    assert sorted(names) == sorted(report.BLOCKS), "every generator has one block, and every block a generator"


# Tables that define things (terms, names, files) rather than report measurements.
DESCRIPTIVE_TABLES = {"| term | value | why |", "| name | what |", "| file | what |", "| file | what | made by |",
                      "| guarantee | how | tested in |", "| field | what, per step |"}


def test_no_measured_figure_stands_outside_a_generated_block():
    from studies import report

    text = "\n".join(report.BLOCK.sub("", document(path)) for path in PROSE)
    text = re.sub(r"```.*?```", "", text, flags=re.S)
    lines = text.splitlines()
    headers = {line.strip() for line, rule in zip(lines, lines[1:])
               if line.startswith("|") and (rule.startswith("|--") or rule.startswith("| --"))}
    assert headers <= DESCRIPTIVE_TABLES, headers - DESCRIPTIVE_TABLES
    # Measured rates and throughputs in prose: decimals with a percent sign, or figures per second.
    figures = re.findall(r"\b\d+\.\d+ ?%|\b\d[\d,.]* (?:env )?(?:steps|updates|decisions|samples)/s", text)
    assert not figures, figures


def test_the_known_limits_mixture_figures_equal_their_ablation_files():
    # The whole-percent figures the known limits quote for the priced mixture PQN, rounded from committed files.
    import json

    ablations = ROOT / "docs" / "ablations"
    text = " ".join(document(PLANNERS).split())

    def read(path):
        return json.loads((ablations / path).read_text())

    sweep = {row["label"]: row["mean_success"] for row in read("mixture_pqn_proximity/summary.json")["rows"]}
    alone = read("mixture_pqn_proximity/preset_alone/eval.json")
    planner = read("velocity_obstacle_suite/results.json")["methods"]["velocity_obstacle"]["scenarios"]
    priced = read("mixture_pqn_proximity/eval.json")["seed_1"]  # member 1: proximity_weight 4
    pct = lambda rate: f"{_whole(rate)}%"  # noqa: E731
    assert (f"from {pct(sweep['env.proximity_weight=0'])} to {pct(sweep['env.proximity_weight=4'])}" in text)
    seed = alone["seed_0"]
    mean_alone = np.mean([r["success_rate"] for r in seed.values()])
    assert (f"({alone['train_wall_s']:.0f} s) the preset reached {pct(mean_alone)} "
            f"(the trap {pct(seed['trap']['success_rate'])}, "
            f"circle_crossing {pct(seed['circle_crossing']['success_rate'])}, random "
            f"{pct(seed['random']['success_rate'])})") in text.replace("one seed, ", "")
    assert f"the trap {pct(priced['trap']['success_rate'])}" in text
    assert planner["random"]["success_rate"] > 0.99


def test_the_prose_on_the_three_seed_pqn_equals_the_comparison_file():
    # The whole-number figures the README's prose gives for mixture-pqn on the test split (its table is generated).
    import json

    from studies import report

    docs = ROOT / "docs"
    text = " ".join(document(PLANNERS).split())
    methods = json.loads((docs / "results.json").read_text())["methods"]
    evaluation = json.loads((docs / "runs" / "mixture-pqn" / "eval.json").read_text())
    seeds = [methods[f"pqn:mixture-pqn/seed{i}"]["scenarios"] for i in range(3)]
    vo = methods["velocity_obstacle"]["scenarios"]
    pct = _whole
    rates = lambda *names: [seed[n]["success_rate"] for seed in seeds for n in names]  # noqa: E731
    deviation = lambda s: np.mean([r["deviation_mean_m"] for r in s.values()])  # noqa: E731
    easy, hard = rates("crossing", "crossing_angle", "overtaking", "clutter"), rates("circle_crossing", "random")
    assert f"it is at {pct(min(easy))} to {pct(max(easy))}% on crossing, crossing_angle, overtaking and clutter" in text
    trap_margins = [r - vo["trap"]["success_rate"] for r in rates("trap")]
    assert f"in the trap by {pct(min(trap_margins))} to {pct(max(trap_margins))} points" in text
    assert (f"({pct(min(hard))} to {pct(max(hard))}% against the velocity obstacle's "
            f"{pct(vo['circle_crossing']['success_rate'])} and {pct(vo['random']['success_rate'])}%)") in text
    ratios = [deviation(seed) / deviation(vo) - 1 for seed in seeds]
    assert all(0.2 <= r <= 0.3 for r in ratios) and "a mean deviation about a quarter larger" in text
    spread = max(max(rates(n)) - min(rates(n)) for n in ("circle_crossing", "random", "trap"))
    assert f"Seeds differ by up to {pct(spread)} points on the hard scenes" in text
    chosen = seeds[report.chosen_seed(evaluation)]
    assert pct(chosen["circle_crossing"]["success_rate"]) == pct(chosen["random"]["success_rate"])
    assert (f"reaches {pct(chosen['circle_crossing']['success_rate'])}% on circle_crossing and random against the "
            f"95% floor and the velocity obstacle's {pct(vo['circle_crossing']['success_rate'])}%, "
            f"{pct(chosen['trap']['success_rate'])}% in the trap") in text
    assert (f"deviates {deviation(chosen):.2f} m on average against the velocity obstacle's {deviation(vo):.2f} m"
            in text)
    assert f"(`make train-mixture-pqn`, {evaluation['train_wall_s']:,.0f} s)" in text


def test_the_prose_on_training_under_noise_equals_its_runs():
    # The whole-percent means of the sensing runs' own validation checks, as "Training under noise" gives them.
    import json

    from studies import report

    docs = ROOT / "docs"
    text = " ".join(document(SENSING).split())
    evaluation = json.loads((docs / "runs" / "mixture-pqn-sensing" / "eval.json").read_text())
    first = json.loads((docs / "ablations" / "sensing_first_run" / "eval.json").read_text())
    pct = lambda rate: f"{_whole(rate)}%"  # noqa: E731
    mean = lambda member: np.mean([r["success_rate"] for r in member.values()])  # noqa: E731
    chosen = report.chosen_seed(evaluation)
    others = [i for i in range(3) if i != chosen]
    assert chosen == 2 and mean(evaluation["seed_1"]) < 0.5
    assert (f"seed {chosen}, at {pct(mean(evaluation[f'seed_{chosen}']))} (seed {others[0]} "
            f"{pct(mean(evaluation[f'seed_{others[0]}']))}; seed 1's greedy policy stalls, "
            f"{pct(mean(evaluation['seed_1']))})") in text
    assert f"(`docs/runs/mixture-pqn-sensing/`, {evaluation['train_wall_s']:,.0f} s)" in text
    assert f"reached {pct(mean(first['seed_0']))} on the same check" in text


def test_the_prose_on_the_tracked_image_check_equals_its_validation_record():
    # The whole-percent figures of the validation check that chose the +tracks policy for the medium bar.
    import json

    text = " ".join(document(SENSING).split())
    record = json.loads((ROOT / "docs" / "ablations" / "tracked_image_policy" / "results.json").read_text())
    assert record["split"] == "validation" and record["episodes"] == 100 and list(record["results"]) == ["medium"]
    methods = record["results"]["medium"]
    tracked, noisy = methods["pqn:mixture-pqn/seed2+tracks"], methods["pqn:mixture-pqn-sensing/seed2+tracks"]
    rate = lambda entry, s: _whole(entry["scenarios"][s]["success_rate"])  # noqa: E731
    assert all(rate(tracked, s) == "100" for s in ("crossing", "crossing_angle", "overtaking", "clutter"))
    assert (f"at 100% on crossing, crossing_angle, overtaking and clutter, {rate(tracked, 'circle_crossing')}% on "
            f"circle_crossing, {rate(tracked, 'random')}% on random and {rate(tracked, 'trap')}% in the trap") in text
    planners = [label for label, m in methods.items() if "planner" in m["source"]]
    reached = [s for s in record["scenarios"] if tracked["scenarios"][s]["success_ci95"][1]
               >= max(methods[p]["scenarios"][s]["success_rate"] for p in planners)]
    assert len(reached) == 6 and set(record["scenarios"]) - set(reached) == {"trap"}
    assert max(methods[p]["scenarios"]["trap"]["success_rate"] for p in planners) == 1.0
    assert f"({rate(noisy, 'circle_crossing')} and {rate(noisy, 'random')}% on the dense scenes)" in text


def test_the_prose_on_where_learning_wins_under_noise_equals_the_study():
    # The whole-number figures of "Where learning wins, and where it does not", from the sensing study's file.
    import json

    text = " ".join(document(SENSING).split())
    study = json.loads((ROOT / "docs" / "sensing" / "results.json").read_text())["results"]
    rate = lambda level, label, s: 100 * study[level][label]["scenarios"][s]["success_rate"]  # noqa: E731
    pct = lambda value: _whole(value / 100)  # noqa: E731  (rate() is in percent)
    noisy, clean = "pqn:mixture-pqn-sensing/seed2", "pqn:mixture-pqn/seed2"
    tracked = clean + "+tracks"
    noisy_levels = [level for level in study if level != "none"]
    planners = [label for label, m in study["medium"].items() if "planner" in m["source"]]
    best = lambda level, s: max(rate(level, p, s) for p in planners)  # noqa: E731
    scenarios = list(study["medium"][tracked]["scenarios"])
    dense = ("circle_crossing", "random")
    assert all(rate(level, tracked, "circle_crossing") > best(level, "circle_crossing") for level in noisy_levels)
    upper = lambda level, label, s: 100 * study[level][label]["scenarios"][s]["success_ci95"][1]  # noqa: E731
    assert all(upper(level, tracked, "random") >= best(level, "random") for level in noisy_levels)
    gap = max(best(level, s) - rate(level, tracked, s) for level in noisy_levels for s in scenarios)
    assert gap == best("low", "trap") - rate("low", tracked, "trap")
    assert f"at most {pct(gap)} points behind the best of them anywhere (the trap at `low`)" in text
    for level in ("medium", "high"):  # raw reports keep up with no planner on the dense scenes beyond low
        assert all(upper(level, label, s) < best(level, s) for label in (noisy, clean) for s in dense)
    assert (f"at `medium` {pct(rate('medium', tracked, dense[0]))}% on circle_crossing against the best tracked "
            f"planner's {pct(best('medium', dense[0]))}%, and {pct(rate('medium', tracked, dense[1]))}% on random "
            f"against {pct(best('medium', dense[1]))}% (inside its interval); at `high` "
            f"{pct(rate('high', tracked, dense[0]))} and {pct(rate('high', tracked, dense[1]))}% against "
            f"{pct(best('high', dense[0]))} and {pct(best('high', dense[1]))}%") in text
    drop = lambda label, s: rate("none", label, s) - rate("high", label, s)  # noqa: E731
    steady = ("crossing", "crossing_angle", "overtaking", "clutter")
    assert (f"loses at most {pct(max(drop(tracked, s) for s in steady))} points on crossing, crossing_angle, "
            f"overtaking and clutter, {pct(drop(tracked, dense[0]))} on circle_crossing and "
            f"{pct(drop(tracked, dense[1]))} on random, where the dynamic window loses "
            f"{pct(drop('dynamic_window', dense[0]))} and {pct(drop('dynamic_window', dense[1]))}") in text
    trap = study["none"][tracked]["scenarios"]["trap"]
    assert trap["collision_rate"] == 0 and trap["timeout_rate"] > 0  # "its failures there ... are all timeouts"
    assert (f"({pct(rate('none', tracked, 'trap'))}% with no noise, {pct(rate('medium', tracked, 'trap'))}% at "
            f"`medium`, {pct(rate('high', tracked, 'trap'))}% at `high`)") in text
    behind = [s for s in scenarios if upper("medium", tracked, s) < best("medium", s)]
    assert behind == ["overtaking", "trap"] and "reaches every tracked planner on five scenarios of seven" in text
    assert all(pct(best("medium", s) - rate("medium", tracked, s)) == "2" for s in behind)
    assert all(max(planners, key=lambda p: rate("medium", p, s)) == "vortex_field" for s in behind)
    overtaking = study["none"][tracked]["scenarios"]["overtaking"]
    assert round(overtaking["timeout_rate"] * overtaking["episodes"]) == 1  # "every failure but one a collision"
    assert (f"with no noise it is at {pct(rate('none', tracked, 'overtaking'))}% on overtaking (every failure but "
            f"one a collision) and {pct(rate('none', tracked, 'trap'))}% in the trap") in text
    assert all(rate(level, tracked, "crossing") == 100 for level in study)
    assert (f"its crossing success falls from {pct(rate('none', clean, 'crossing'))}% to "
            f"{pct(rate('medium', clean, 'crossing'))}% at `medium` and {pct(rate('high', clean, 'crossing'))}% at "
            "`high`, where with the tracks it holds 100% at every level") in text
    robust = ("crossing", "overtaking", "clutter", "trap")
    assert (f"from `none` to `high` it loses at most {pct(max(drop(noisy, s) for s in robust))} points on crossing, "
            "overtaking, clutter and the trap") in text
    assert (f"({pct(rate('none', noisy, dense[0]))} and {pct(rate('none', noisy, dense[1]))}% with no noise, "
            f"{pct(rate('medium', noisy, dense[0]))} and {pct(rate('medium', noisy, dense[1]))}% at `medium`), and "
            f"the tracks barely change that ({pct(rate('medium', noisy + '+tracks', dense[0]))} and "
            f"{pct(rate('medium', noisy + '+tracks', dense[1]))}% at `medium`)") in text
    vortex = max(rate("none", "vortex_field", s) - rate(level, "vortex_field", s)
                 for level in study for s in study[level]["vortex_field"]["scenarios"])
    assert f"the vortex field, which reads positions only, loses at most {pct(vortex)} points anywhere" in text


def test_the_sensing_looks_shared_cells_are_identical_as_the_readme_says():
    # The README explains the look's "with uncommitted changes" by the cells it shares with the clean look before.
    import json
    import subprocess

    text = " ".join(document(SENSING).split())
    shown = subprocess.run(["git", "show", "1ea2e49:docs/sensing/results.json"], cwd=ROOT,
                           capture_output=True, text=True)
    if shown.returncode != 0:
        pytest.skip("the previous look's record is not in this clone's history (a shallow clone)")
    before = json.loads(shown.stdout)
    now = json.loads((ROOT / "docs" / "sensing" / "results.json").read_text())
    assert before["provenance"]["commit"].startswith("caf75d6") and not before["provenance"]["dirty"]
    assert now["provenance"]["commit"].startswith("840a9d1") and now["provenance"]["dirty"]
    shared = [(level, label, s) for level, methods in before["results"].items() for label, m in methods.items()
              for s in m["scenarios"]]
    assert all(before["results"][lv][m]["scenarios"][s] == now["results"][lv][m]["scenarios"][s]
               for lv, m, s in shared)
    assert f"the {len(shared)} cells it shares with the previous look (at caf75d6, clean) came out identical" in text


def test_the_learned_policies_tracker_gains_are_the_ones_the_readme_names():
    from jaxplan.evaluation import perception

    text = " ".join(document("docs/sensing.md").split())
    gains = perception.DEFAULT_GAINS
    assert (f"untuned defaults (`alpha` {gains['alpha']:g}, `beta` {gains['beta']:g}, `gate` {gains['gate']:g} m, "
            f"`confirm_hits` {gains['confirm_hits']:g})") in text


def test_the_prose_on_the_second_sensing_look_equals_its_records():
    # The figures of "A second look": the test look's file, the first look's, and the validation choice.
    import json

    from jaxplan.evaluation import perception

    docs = ROOT / "docs"
    text = " ".join(document(SENSING).split())
    second = json.loads((docs / "sensing" / "ensemble" / "results.json").read_text())["results"]
    first = json.loads((docs / "sensing" / "results.json").read_text())["results"]
    chosen, old = "pqn:mixture-pqn-rerun/ensemble+tracks", "pqn:mixture-pqn/seed2+tracks"
    cell = lambda study, level, label, s: study[level][label]["scenarios"][s]  # noqa: E731
    pct = lambda study, level, label, s: _whole(cell(study, level, label, s)["success_rate"])  # noqa: E731
    planners = [label for label, m in second["medium"].items() if "planner" in m["source"]]
    shared = [(level, p, s) for level in second for p in planners for s in second[level][p]["scenarios"]]
    assert len(shared) == 112 and all(cell(second, *c) == cell(first, *c) for c in shared)
    assert "all 112 of their cells came out identical" in text
    best = {s: max(planners, key=lambda p: cell(second, "medium", p, s)["success_rate"]) for s in
            second["medium"][chosen]["scenarios"]}
    reached = [s for s, p in best.items() if cell(second, "medium", chosen, s)["success_ci95"][1]
               >= cell(second, "medium", p, s)["success_rate"]]
    assert reached == ["crossing_angle", "overtaking", "circle_crossing", "random"]
    assert best["circle_crossing"] == "potential_field" and best["random"] == "dynamic_window"
    assert (f"(84% against the potential field's {pct(second, 'medium', 'potential_field', 'circle_crossing')}%)"
            in text and pct(second, "medium", chosen, "circle_crossing") == "84")
    assert (f"({pct(second, 'medium', chosen, 'random')}% against the dynamic window's "
            f"{pct(second, 'medium', 'dynamic_window', 'random')}%)") in text
    crossing = cell(second, "medium", chosen, "crossing")
    assert round(crossing["collision_rate"] * crossing["episodes"]) == 6 and crossing["episodes"] == 200
    assert (f"crossing ({pct(second, 'medium', chosen, 'crossing')}% against 100%: six collisions in 200), clutter "
            f"(three failures in 200 against none) and the trap ({pct(second, 'medium', chosen, 'trap')}% against "
            f"{pct(second, 'medium', best['trap'], 'trap')}%)") in text
    clutter = cell(second, "medium", chosen, "clutter")
    assert round((1 - clutter["success_rate"]) * clutter["episodes"]) == 3
    assert cell(second, "medium", best["clutter"], "clutter")["success_rate"] == 1.0
    assert ("(" + ", ".join(pct(first, "medium", old, s) for s in ("crossing", "clutter")) + " and "
            + pct(first, "medium", old, "trap") + "%)") in text
    assert (f"{pct(second, 'high', chosen, 'crossing')}% on crossing, where the first "
            f"look's held {pct(first, 'high', old, 'crossing')}%") in text
    trap = cell(second, "none", chosen, "trap")
    assert trap["timeout_rate"] == pytest.approx(1 - trap["success_rate"])
    assert f"in the trap ({pct(second, 'none', chosen, 'trap')}%, every failure a timeout)" in text
    tracker = {n: json.loads((docs / "ablations" / "ensemble_tracked_image" / "tracker" / f"{n}.json").read_text())
               for n in ("ensemble", "chosen")}
    margin = 100 * (tracker["ensemble"]["chosen_mean_success"] - tracker["chosen"]["chosen_mean_success"])
    assert round(margin, 1) == 0.1
    assert (f"({_whole(tracker['ensemble']['chosen_mean_success'])}%, a tenth of a point above the run's own chosen "
            "member") in text
    assert second["high"][chosen]["source"]["tracker"] == tracker["ensemble"]["chosen"]
    high = json.loads((docs / "ablations" / "ensemble_tracked_image" / "tracker" / "ensemble_high.json").read_text())
    defaults = {k: float(v) for k, v in perception.DEFAULT_GAINS.items()}
    medium_gains = [p for p in high["points"] if {k: p[k] for k in defaults} == tracker["ensemble"]["chosen"]]
    assert high["split"] == "validation" and high["level"] == "high" and high["chosen"] == defaults
    assert (f"keeps the tracker's defaults, at {_whole(high['chosen_mean_success'])}% mean success against "
            f"{_whole(medium_gains[0]['mean_success'])}% for the `medium` gains") in text
    evaluation = json.loads((docs / "runs" / "mixture-pqn-rerun" / "eval.json").read_text())
    assert f"`docs/runs/mixture-pqn-rerun/` with its final params, {evaluation['train_wall_s']:,.0f} s" in text


def _retired_reaching(methods: dict, learned: str, scenarios: list[str]) -> list[str]:
    """The rule that chose the sensing study's looks before issue 34 retired it, kept here only to check the
    study's history as its README tells it: the scenarios where `learned`'s upper Wilson bound reaches the best
    planner's point estimate (the planner's own uncertainty ignored)."""
    planners = [label for label, m in methods.items() if "planner" in m["source"]]
    return [s for s in scenarios if methods[learned]["scenarios"][s]["success_ci95"][1]
            >= max(methods[p]["scenarios"][s]["success_rate"] for p in planners)]


def _retired_candidates() -> list[dict]:
    """The tracks candidates ranked as the retired rule ranked them (most scenarios reached, then mean success)."""
    from studies import report

    studies, planners = report._validation_studies(str(ROOT / report.SOURCES["tracks_validation"]), "medium")
    rows = []
    for name, record in studies.items():
        for label, entry in record["results"]["medium"].items():
            if "planner" in entry["source"] or not entry["reads"].endswith("of the tracks"):
                continue
            rates = {s: entry["scenarios"][s]["success_rate"] for s in record["scenarios"]}
            rows.append({"label": label, "study": name, "rates": rates, "mean_success": np.mean(list(rates.values())),
                         "reached": _retired_reaching({**planners, label: entry}, label, record["scenarios"])})
    return sorted(rows, key=lambda r: (-len(r["reached"]), -r["mean_success"]))


def test_the_retired_rule_is_the_lenient_one_issue_34_describes():
    # Nine episodes behind the planner in 200 and still "reaching": why the rule was retired for the paired words.
    from jaxplan.evaluation import comparison
    from jaxplan.evaluation.rollouts import wilson_interval

    planner = {"source": {"planner": "p"}, "scenarios": {"s": {"success_rate": 109 / 200}}}
    mine = {"source": {}, "scenarios": {"s": {"success_rate": 0.5, "success_ci95": list(wilson_interval(100, 200))}}}
    assert _retired_reaching({"p": planner, "m": mine}, "m", ["s"]) == ["s"]
    assert comparison.unpaired(100, 200, 109, 200).word == "behind"


def test_the_prose_on_training_on_the_tracks_equals_its_records():
    # "A third design": the runs' wall clocks and own checks, and the validation choice by the Makefile's rule.
    import json
    import re


    docs = ROOT / "docs"
    text = " ".join(document(SENSING).split())

    def check(run):
        evaluation = json.loads((docs / "runs" / run / "eval.json").read_text())
        means = {seed: np.mean([r["success_rate"] for r in evaluation[seed].values()])
                 for seed in evaluation if seed.startswith("seed_")}
        return evaluation, means

    tracks, tracks_means = check("mixture-pqn-tracks")
    medium, _ = check("mixture-pqn-tracks-medium")
    finetune, _ = check("mixture-pqn-tracks-finetune")
    _, raw_means = check("mixture-pqn-sensing")
    assert f"`docs/runs/mixture-pqn-tracks/`, {tracks['train_wall_s']:,.0f} s on the AMD EPYC host" in text
    assert f"`docs/runs/mixture-pqn-tracks-medium/`, {medium['train_wall_s']:,.0f} s)" in text
    assert f"`docs/runs/mixture-pqn-tracks-finetune/`, {finetune['train_wall_s']:,.0f} s)" in text
    assert "(`--init-params`, exploration from 0.1, half the budget" in text
    config = json.loads((docs / "runs" / "mixture-pqn-tracks-finetune" / "config.json").read_text())
    assert (config["init_params"] == "docs/runs/mixture-pqn-rerun" and config["epsilon_start"] == 0.1
            and config["total_env_steps"] * 2
            == json.loads((docs / "runs" / "mixture-pqn-tracks" / "config.json").read_text())["total_env_steps"])
    best = max(tracks_means, key=tracks_means.get)
    assert (f"the first reached {_whole(tracks_means[best])}% mean success (seed {best[-1]}), where "
            f"`mixture-pqn-sensing`, trained on the raw reports, reached {_whole(max(raw_means.values()))}%") in text
    later = ("finetune-more-", "finetune-third-")  # the fourth look's candidates, added after the third look
    rows = [row for row in _retired_candidates() if not row["study"].startswith(later)]
    by_label = {row["label"]: row for row in rows}
    previous = by_label["pqn:mixture-pqn-rerun/ensemble+tracks"]  # the policy the second look played
    scratch = [row for row in rows if row["label"].split("/")[0] in ("pqn:mixture-pqn-tracks",
                                                                       "pqn:mixture-pqn-tracks-medium")]
    score = lambda row: (len(row["reached"]), row["mean_success"])  # noqa: E731 (the rule's order)
    assert len(scratch) == 4 and all(score(r) < score(previous) for r in scratch)
    first = [row for row in scratch if row["label"].startswith("pqn:mixture-pqn-tracks/")]
    assert all(row["rates"][s] > previous["rates"][s] for row in first for s in ("crossing", "trap"))
    assert all(row["rates"][s] < previous["rates"][s] for row in first for s in ("circle_crossing", "random"))
    assert max(first, key=lambda row: row["mean_success"])["rates"]["trap"] == 1.0
    assert max(r["mean_success"] for r in scratch if r not in first) < max(r["mean_success"] for r in first)
    chosen = rows[0]
    assert chosen["label"] == "pqn:mixture-pqn-tracks-finetune/ensemble"
    assert len(chosen["reached"]) == 6 and "trap" not in chosen["reached"]
    assert "its ensemble reaches every tracked planner on six scenarios of seven on validation, all but the trap" \
        in text
    # The rule the README and the Makefile state is the one the block applies, and the look plays its choice.
    makefile = document(SENSING)
    assert re.search(r"most scenarios on which the interval reaches every tracked planner's rate\s*#?\s*"
                     r"\(the planners of the first line's record\), ties to mean success", makefile)
    assert "TRACKS_FINETUNE := docs/runs/mixture-pqn-tracks-finetune" in makefile
    assert "TRACKS_LOOK := --policy $(TRACKS_FINETUNE) --seed-index ensemble" in makefile


def test_the_prose_on_the_fourth_sensing_look_equals_its_records():
    # "A fourth look": the two further budgets, the rule's choice among every candidate, and the look's verdict.
    import json
    import re


    docs = ROOT / "docs"
    text = " ".join(document(SENSING).split())
    makefile = document(SENSING)
    chain = {"mixture-pqn-tracks-finetune-more": "docs/runs/mixture-pqn-tracks-finetune",
             "mixture-pqn-tracks-finetune-third": "docs/runs/mixture-pqn-tracks-finetune-more"}
    first = json.loads((docs / "runs" / "mixture-pqn-tracks-finetune" / "config.json").read_text())
    for run, source in chain.items():
        config = json.loads((docs / "runs" / run / "config.json").read_text())
        assert config["init_params"] == source and config["epsilon_start"] == 0.1
        assert {k: v for k, v in config.items() if k not in ("init_params", "run_dir")} == \
            {k: v for k, v in first.items() if k not in ("init_params", "run_dir")}  # the same recipe again
        wall = json.loads((docs / "runs" / run / "eval.json").read_text())["train_wall_s"]
        assert f"`docs/runs/{run}/`, {wall:,.0f} s)" in text
    rows = _retired_candidates()
    chosen = rows[0]
    assert chosen["label"] == "pqn:mixture-pqn-tracks-finetune-third/seed1" and len(chosen["reached"]) == 7
    assert all(len(row["reached"]) < 7 for row in rows[1:])
    assert chosen["rates"]["trap"] == 1.0 and "with every trap episode a success" in text
    ensemble = next(row for row in rows if row["label"] == "pqn:mixture-pqn-tracks-finetune-third/ensemble")
    assert len(ensemble["reached"]) == 6 and "trap" not in ensemble["reached"]
    assert "THIRD_LOOK := --policy $(TRACKS_THIRD) --seed-index chosen" in makefile
    assert "TRACKS_THIRD := docs/runs/mixture-pqn-tracks-finetune-third" in makefile
    assert re.search(r"a candidate gets a test look only if it reaches every tracked planner on\s*#?\s*all seven "
                     r"scenarios on validation", makefile)
    # The members alone in the trap: the chosen member's record agrees with its validation study's.
    members = {}
    for seed in range(3):
        record = json.loads((docs / "ablations" / "tracks_members" / f"seed{seed}" / "results.json").read_text())
        assert record["split"] == "validation" and record["scenarios"] == ["trap"]
        members[seed] = record["results"]["medium"][f"pqn:mixture-pqn-tracks-finetune/seed{seed}"]["scenarios"]["trap"]
    study = json.loads((docs / "ablations" / "tracks_training" / "finetune-chosen" / "results.json").read_text())
    assert members[1] == study["results"]["medium"]["pqn:mixture-pqn-tracks-finetune/seed1"]["scenarios"]["trap"]
    # The look: every planner cell as in the third look, and the bar's level reached on every scenario.
    look = json.loads((docs / "sensing" / "third" / "results.json").read_text())
    third = json.loads((docs / "sensing" / "tracks" / "results.json").read_text())["results"]
    assert look["split"] == "test" and look["episodes"] == 200
    look = look["results"]
    mine = "pqn:mixture-pqn-tracks-finetune-third/seed1"
    planners = [label for label, m in look["medium"].items() if "planner" in m["source"]]
    assert len(planners) == 4 and all(look[lv][p]["scenarios"] == third[lv][p]["scenarios"]
                                      for lv in look for p in planners)
    assert len(_retired_reaching(look["medium"], mine, list(look["medium"][mine]["scenarios"]))) == 7
    pct = lambda level, label, s: _whole(look[level][label]["scenarios"][s]["success_rate"])  # noqa: E731
    best = lambda level, s: max(planners, key=lambda p: look[level][p]["scenarios"][s]["success_rate"])  # noqa: E731
    assert all(look["medium"][mine]["scenarios"][s]["success_rate"] == 1.0
               for s in ("crossing", "crossing_angle", "overtaking", "clutter"))
    assert best("medium", "circle_crossing") == "potential_field" and best("medium", "random") == "dynamic_window"
    assert (f"(85% against the potential field's {pct('medium', 'potential_field', 'circle_crossing')}%)" in text
            and pct("medium", mine, "circle_crossing") == "85")
    assert (f"({pct('medium', mine, 'random')}% against the dynamic window's "
            f"{pct('medium', 'dynamic_window', 'random')}%, its interval reaching it)") in text
    trap = {p: look["medium"][p]["scenarios"]["trap"]["success_rate"] for p in (mine, "vortex_field", "dynamic_window")}
    assert round(trap[mine] * 200) == 199 and trap["vortex_field"] == trap["dynamic_window"] == max(
        look["medium"][p]["scenarios"]["trap"]["success_rate"] for p in planners)
    assert f"(100% against the vortex field's and the dynamic window's {_whole(trap['vortex_field'])}%)" in text
    none_trap = look["none"][mine]["scenarios"]["trap"]
    assert none_trap["timeout_rate"] == pytest.approx(1 - none_trap["success_rate"])
    assert f"({pct('none', mine, 'trap')}% at `none`, every failure a timeout" in text
    behind = [round((1 - look["high"][mine]["scenarios"][s]["success_rate"]) * 200)
              for s in ("crossing", "overtaking", "clutter")]
    assert (min(behind), max(behind)) == (1, 6) and all(best("high", s) == "vortex_field"
                                                        for s in ("crossing", "overtaking", "clutter"))
    assert "by one to six episodes in 200 on crossing, overtaking and clutter" in text
    low = look["low"]
    assert round((1 - low[mine]["scenarios"]["trap"]["success_rate"]) * 200) == 3 and best("low", "trap") == \
        "dynamic_window" and _retired_reaching(low, mine, ["random", "trap"]) == []
    assert all(low[mine]["scenarios"]["random"]["success_ci95"][1] < low[p]["scenarios"]["random"]["success_rate"]
               for p in ("velocity_obstacle", "dynamic_window"))  # its interval reaches neither
    assert "at `low` it trails both on random and the dynamic window, by three episodes in 200, in the trap" in text
    # The confirmation: 500 episodes at medium, the same policy, at or above every planner everywhere.
    confirm = json.loads((docs / "sensing" / "third" / "confirm" / "results.json").read_text())
    assert confirm["split"] == "test" and confirm["episodes"] == 500 and list(confirm["results"]) == ["medium"]
    medium = confirm["results"]["medium"]
    assert len(_retired_reaching(medium, mine, confirm["scenarios"])) == 7
    assert all(medium[mine]["scenarios"][s]["success_rate"] >= medium[p]["scenarios"][s]["success_rate"]
               for p in planners for s in confirm["scenarios"])
    assert "now at or above each one's rate on every scenario" in text


def test_the_prose_on_the_third_sensing_look_equals_its_records():
    import json

    docs = ROOT / "docs"
    text = " ".join(document(SENSING).split())
    third = json.loads((docs / "sensing" / "tracks" / "results.json").read_text())
    second = json.loads((docs / "sensing" / "ensemble" / "results.json").read_text())["results"]
    assert third["split"] == "test"
    third = third["results"]
    mine = "pqn:mixture-pqn-tracks-finetune/ensemble"
    cell = lambda study, level, label, s: study[level][label]["scenarios"][s]  # noqa: E731
    pct = lambda study, level, label, s: _whole(cell(study, level, label, s)["success_rate"])  # noqa: E731
    planners = [label for label, m in third["medium"].items() if "planner" in m["source"]]
    shared = [(level, p, s) for level in third for p in planners for s in third[level][p]["scenarios"]]
    assert len(shared) == 112 and all(cell(third, *c) == cell(second, *c) for c in shared)
    best = {s: max(planners, key=lambda p: cell(third, "medium", p, s)["success_rate"]) for s in
            third["medium"][mine]["scenarios"]}
    reached = [s for s, p in best.items() if cell(third, "medium", mine, s)["success_ci95"][1]
               >= cell(third, "medium", p, s)["success_rate"]]
    assert reached == ["crossing", "crossing_angle", "overtaking", "circle_crossing", "random", "clutter"]
    assert all(cell(third, "medium", mine, s)["success_rate"] == 1.0
               for s in ("crossing", "crossing_angle", "overtaking", "clutter"))
    for scenario, planner, name in (("circle_crossing", "potential_field", "potential field"),
                                    ("random", "dynamic_window", "dynamic window"),
                                    ("trap", "vortex_field", "vortex field")):
        assert best[scenario] == planner
        assert (f"({pct(third, 'medium', mine, scenario)}% against the {name}'s "
                f"{pct(third, 'medium', planner, scenario)}%)") in text
    for level in ("none", "medium"):
        trap = cell(third, level, mine, "trap")
        assert trap["timeout_rate"] == pytest.approx(1 - trap["success_rate"])  # every failure a stall
    assert "(70% at `none`, every failure a timeout)" in text and pct(third, "none", mine, "trap") == "70"
    assert f"did in the second look ({pct(second, 'none', 'pqn:mixture-pqn-rerun/ensemble+tracks', 'trap')}%)" in text
    assert ("(" + ", ".join(pct(third, lv, mine, "trap") for lv in ("low", "medium")) + " and "
            + pct(third, "high", mine, "trap") + "% from `low` to `high`)") in text
    failed = [round((1 - cell(third, "high", mine, s)["success_rate"]) * 200) for s in ("crossing", "overtaking",
                                                                                        "clutter")]
    assert min(failed) == 2 and max(failed) == 7
    assert "on crossing, overtaking and clutter by two to seven episodes in 200" in text


def test_the_report_check_passes():
    from studies import report

    assert report.main(["--check"]) == 0


def test_the_readme_is_a_product_page_of_at_most_300_lines():
    assert len(README.read_text().splitlines()) <= 300


def test_the_headline_table_says_what_its_records_say():
    # Apart from the report's code: every cell of the sealed look's tables is read from the look's record here,
    # its rate from the episodes' outcomes and its word from the strictest paired comparison with every planner.
    import json

    from jaxplan.evaluation import comparison

    block = re.search(r"<!-- generated:headline-table -->(.*?)<!-- /generated:headline-table -->",
                      document("README.md"), re.S).group(1)
    look = json.loads((ROOT / "studies" / "final_look" / "look" / "results.json").read_text())
    titles = {"none": "**No noise**", **{level: f"**Sensing level {level}**" for level in ("low", "medium", "high")}}
    assert list(look["results"]) == list(titles)
    sections = block.split("\n**")[1:]
    assert len(sections) == 4
    for level, section in zip(titles, sections):
        assert ("**" + section).startswith(titles[level])
        methods = look["results"][level]
        planners = {p: m["scenarios"] for p, m in methods.items() if "planner" in m["source"]}
        members = {m["source"]["seed_index"]: m["scenarios"] for p, m in methods.items() if p not in planners}
        assert sorted(members) == [0, 1, 2, 3, 4] and len(planners) == 4
        rows = [[c.strip() for c in line.strip("|").split("|")] for line in section.splitlines()
                if line.startswith("| ") and "---" not in line]
        assert rows[0] == ["scenario", "best planner", *(f"seed {i}" for i in range(5)), "mean"]
        assert [r[0] for r in rows[1:]] == look["scenarios"]
        for scenario, best, *cells, mean in rows[1:]:
            rate = {p: sc[scenario]["outcomes"].count("S") / 500 for p, sc in planners.items()}
            top = max(rate, key=rate.get)
            assert best == f"{100 * rate[top]:.1f} ({top})"
            mine = []
            for seed, cell in enumerate(cells):
                entry = members[seed][scenario]
                mine.append(entry["outcomes"].count("S") / 500)
                low = min(comparison.paired(comparison.successes_of(entry["outcomes"]),
                                            comparison.successes_of(sc[scenario]["outcomes"])).low
                          for sc in planners.values())
                assert cell == f"{100 * mine[-1]:.1f} {comparison.verdict(low)}", (level, scenario, cell)
            assert mean == f"{100 * np.mean(mine):.1f}"


def test_sweep_3s_recipe_setting_is_sweep_2s_winner_episode_for_episode_as_the_study_says():
    import json

    folder = ROOT / "studies" / "recipe" / "sweeps"
    three = json.loads((folder / "proximity" / "settings" / "env.proximity_distance=0.5" / "eval.json").read_text())
    two = json.loads((folder / "trap-weight" / "settings" / "env.mixture_trap_weight=4" / "eval.json").read_text())
    cells = [(seed, s) for seed in three if seed.startswith("seed_") for s in three[seed]]
    assert len(cells) == 21 and all(three[k][s]["outcomes"] == two[k][s]["outcomes"] for k, s in cells)
    assert "every one of its 21 seed-scenario figures, and every episode's outcome, is the same" in \
        " ".join(document("studies/recipe/README.md").split())


def _late_training_success(path):
    """`late(seed, scenario)`: a run's training success on one mixture component over the last quarter of its
    metrics, weighted by the episodes each log row counted."""
    import csv

    with open(path) as f:
        rows = list(csv.DictReader(f))
    last = max(int(r["env_steps"]) for r in rows)

    def late(seed, name):
        mine = [r for r in rows if r["seed"] == str(seed) and int(r["env_steps"]) > 0.75 * last]
        episodes = sum(int(r[f"episodes/{name}"]) for r in mine)
        return sum(float(r[f"success_rate/{name}"] or 0) * int(r[f"episodes/{name}"]) for r in mine) / episodes

    return late


def test_the_check_reading_equals_its_record():
    # studies/recipe/README.md, "What the check says": over the last quarter of training every seed passes fewer
    # than nine circle_crossing and random training episodes in ten; seed 1 passes nearly every training trap
    # episode yet four validation episodes in five greedily.
    import json

    folder = ROOT / "studies" / "recipe" / "check"
    late = _late_training_success(folder / "metrics.csv")

    assert all(late(seed, name) < 0.9 for seed in range(5) for name in ("circle_crossing", "random"))
    evaluation = json.loads((folder / "eval.json").read_text())
    assert late(1, "trap") > 0.95 and evaluation["seed_1"]["trap"]["success_rate"] < 0.85
    assert evaluation["seed_4"]["clutter"]["success_rate"] < min(evaluation[f"seed_{i}"]["clutter"]["success_rate"]
                                                                for i in range(4)) - 0.05
    assert evaluation["seed_1"]["trap"]["success_rate"] < min(evaluation[f"seed_{i}"]["trap"]["success_rate"]
                                                             for i in (0, 2, 3, 4)) - 0.1
    assert evaluation["train_wall_s"] < 3600
    assert f"the check's five seeds trained in {evaluation['train_wall_s'] / 60:.1f} minutes" in \
        " ".join(document("studies/recipe/README.md").split())
    crowds = ("circle_crossing", "random")
    assert all(evaluation[f"seed_{i}"][s]["success_rate"] < 0.95 for i in range(5) for s in crowds)
    text = " ".join(document("studies/recipe/README.md").split())
    assert "fewer than nine training episodes in ten" in text and "in four validation episodes in five" in text


def test_the_noisy_half_reading_equals_its_record():
    # studies/recipe/README.md, "What the noisy half says".
    import json

    from jaxplan.evaluation import comparison

    folder = ROOT / "studies" / "recipe" / "check-noisy"
    results = json.loads((folder / "results.json").read_text())["results"]["medium"]
    planners = {p: m for p, m in results.items() if "planner" in m["source"]}
    members = {f"seed {m['source']['seed_index']}": m["scenarios"] for label, m in results.items()
               if label not in planners}
    assert len(members) == 5

    def strictest(scenario, mine):
        return comparison.strictest(mine[scenario], {p: m["scenarios"][scenario] for p, m in planners.items()})

    for mine in members.values():
        for crowd in ("circle_crossing", "random"):
            assert mine[crowd]["success_rate"] < 0.95 and strictest(crowd, mine)[1].word == "behind"
        assert strictest("clutter", mine)[1].word == "behind"
        assert mine["trap"]["success_rate"] >= 0.98
    level = [comparison.compare(m["trap"], planners["dynamic_window"]["scenarios"]["trap"]).word != "behind"
             for m in members.values()]
    assert sum(level) == 4
    assert planners["potential_field"]["scenarios"]["trap"]["success_rate"] == 0
    assert all(max(planners, key=lambda p: planners[p]["scenarios"][s]["success_rate"]) == "potential_field"
               for s in ("circle_crossing", "random"))
    for s in ("crossing_angle", "circle_crossing", "random"):
        assert members["seed 3"][s]["success_rate"] < min(m[s]["success_rate"] for k, m in members.items()
                                                          if k != "seed 3")
    minutes = json.loads((folder / "eval.json").read_text())["train_wall_s"] / 60
    text = " ".join(document("studies/recipe/README.md").split())
    assert f"trained in one program in {minutes:.1f} minutes" in text and "at least 98 episodes in 100" in text
    assert "four of the five are as good as the tracked dynamic window" in text
    assert "every seed is behind the strictest tracked planner on circle_crossing, random and clutter" in text


def test_sweep_5s_reading_equals_its_record():
    # studies/recipe/README.md, "What sweep 5 says".
    import json

    from jaxplan.evaluation import comparison

    folder = ROOT / "studies" / "recipe" / "sweeps"

    def members(path):
        evaluation = json.loads(path.read_text())
        return {k: v for k, v in evaluation.items() if k.startswith("seed_")}

    steps = {n: members(folder / "env-steps" / str(n) / "settings" / "env.mixture_crowd_weight=1" / "eval.json")
             for n in (491_520, 983_040, 1_966_080)}

    def score(seeds):
        return min(sum(r["success_rate"] for r in scenarios.values()) / len(scenarios) for scenarios in seeds.values())

    def paired(n, scenario):
        pooled = lambda seeds: np.concatenate([comparison.successes_of(seeds[k][scenario]["outcomes"])  # noqa: E731
                                               for k in sorted(seeds)])
        return comparison.paired(pooled(steps[n]), pooled(steps[491_520]))

    gain = score(steps[1_966_080]) - score(steps[491_520])
    assert round(100 * gain, 1) == 2.5 and score(steps[983_040]) - score(steps[491_520]) < 0.02
    for n in (983_040, 1_966_080):
        assert 0.075 <= paired(n, "random").difference <= 0.085 and paired(n, "random").low > 0
        assert paired(n, "circle_crossing").low < 0 < paired(n, "circle_crossing").high
        assert paired(n, "trap").high < 0
    sweep4 = members(folder / "crowd-weight" / "settings" / "env.mixture_crowd_weight=1" / "eval.json")
    assert round(100 * (score(sweep4) - score(steps[491_520])), 1) == 1.1
    assert all(r[s]["success_rate"] < 0.95 for seeds in steps.values() for r in seeds.values()
               for s in ("circle_crossing", "random"))
    walls = {n: json.loads((folder / "env-steps" / str(n) / "settings" / "env.mixture_crowd_weight=1" /
                            "eval.json").read_text())["train_wall_s"] for n in steps}
    first = json.loads((ROOT / "studies" / "recipe" / "check" / "eval.json").read_text())["train_wall_s"]
    rate_here, rate_first = 3 * 491_520 / walls[491_520], 5 * 491_520 / first
    five_long = 5 * 1_966_080
    assert 45 < five_long / (3 * 1_966_080 / walls[1_966_080]) / 60 < 47 and 110 < five_long / rate_first / 60 < 130
    for n in (983_040, 1_966_080):
        assert paired(n, "crossing").low > 0
        assert paired(n, "circle_crossing").low < -0.03 and paired(n, "circle_crossing").high > 0
    text = " ".join(document("studies/recipe/README.md").split())
    assert f"three seeds of the longer recipe trained in {walls[1_966_080] / 60:.1f} minutes, so five take about 46" \
        in text
    assert f"which trained {rate_here / rate_first:.1f} times fewer env steps per second, they would take about two " \
        "hours" in text
    assert f"the clean recipe's three seeds trained in {walls[491_520] / 60:.1f} minutes (sweep 5), against the " \
        f"first check's {first / 60:.1f} for five" in text
    assert "a score 2.5 points above the recipe's in the same sweep" in text
    assert "the recipe itself scored 1.1 points lower in its own program here than in sweep 4's" in text


def test_the_longer_checks_reading_equals_its_record():
    # studies/recipe/README.md, "What the check of the longer recipe says".
    import json

    from jaxplan.evaluation import comparison

    folder = ROOT / "studies" / "recipe" / "check-long"
    evaluation = json.loads((folder / "eval.json").read_text())
    planners = json.loads((ROOT / "studies" / "recipe" / "planners_validation" / "results.json").read_text())["methods"]
    late = _late_training_success(folder / "metrics.csv")

    def word(seed, scenario):
        return comparison.strictest(evaluation[f"seed_{seed}"][scenario],
                                    {p: m["scenarios"][scenario] for p, m in planners.items()})[1].word

    for seed in range(5):
        for scenario in ("crossing", "crossing_angle", "overtaking", "clutter"):
            assert evaluation[f"seed_{seed}"][scenario]["success_rate"] >= 0.95 and word(seed, scenario) != "behind"
        for scenario in ("circle_crossing", "random", "trap"):
            assert evaluation[f"seed_{seed}"][scenario]["success_rate"] < 0.95 and word(seed, scenario) == "behind"
        assert late(seed, "trap") > 0.99 and evaluation[f"seed_{seed}"]["trap"]["success_rate"] <= 0.94
        assert late(seed, "circle_crossing") < 0.91 and late(seed, "random") < 0.91
    text = " ".join(document("studies/recipe/README.md").split())
    assert f"five seeds in one program in {evaluation['train_wall_s'] / 60:.1f} minutes on this machine" in text
    assert "in more than 99 episodes in 100 (epsilon at its floor), and greedily in at most 94 in 100" in text
    assert "random in fewer than 91 training episodes in 100" in text


def test_the_longer_noisy_half_and_sweep_6_readings_equal_their_records():
    # studies/recipe/README.md, "What its noisy half says", "What sweep 6 says" and "Where it stands".
    import json

    from jaxplan.evaluation import comparison
    from studies import report

    recipe = ROOT / "studies" / "recipe"
    results = json.loads((recipe / "check-noisy-long" / "results.json").read_text())["results"]["medium"]
    planners = {p: m for p, m in results.items() if "planner" in m["source"]}
    members = {m["source"]["seed_index"]: m["scenarios"] for label, m in results.items() if label not in planners}
    assert sorted(members) == [0, 1, 2, 3, 4]

    def noisy_word(seed, scenario):
        return comparison.strictest(members[seed][scenario],
                                    {p: m["scenarios"][scenario] for p, m in planners.items()})[1]

    behind = {(seed, s) for seed in members for s in members[seed] if noisy_word(seed, s).word == "behind"}
    assert len(behind) == 11 and len(members) * len(members[0]) == 35
    assert {s for _, s in behind} == {"circle_crossing", "random", "clutter", "trap"}
    assert sum(s in ("circle_crossing", "random") for _, s in behind) == 9  # most of them the crowds
    assert [seed for seed in members if (seed, "circle_crossing") not in behind] == [3]
    assert all((seed, "random") in behind for seed in members)
    assert [seed for seed in members if (seed, "trap") in behind] == [1] and members[1]["trap"]["success_rate"] == 0.99
    assert -0.032 < noisy_word(1, "trap").low < -0.03  # a tenth of a point past the margin
    assert [seed for seed in members if (seed, "clutter") in behind] == [3]
    assert all(max(planners, key=lambda p: planners[p]["scenarios"][s]["success_rate"]) == "potential_field"
               for s in ("circle_crossing", "random"))
    previous = json.loads((recipe / "check-noisy" / "results.json").read_text())["results"]["medium"]
    assert sum(w == "behind" for label, m in previous.items() if "planner" not in m["source"]
               for w, _, _ in report.against_planners(previous, label, list(m["scenarios"])).values()) == 21
    late = _late_training_success(recipe / "check-noisy-long" / "metrics.csv")
    assert all(late(seed, c) < 0.87 for seed in range(5) for c in ("circle_crossing", "random"))
    assert all(late(seed, "trap") > 0.99 for seed in range(5))
    for check in ("check", "check-noisy", "check-long", "check-noisy-long"):
        late = _late_training_success(recipe / check / "metrics.csv")
        assert all(late(seed, c) < 0.91 for seed in range(5) for c in ("circle_crossing", "random")), check

    # Sweep 6: every seed of the longer check at epsilon 0.02, paired with its own greedy play.
    played = json.loads((recipe / "play-noise" / "results.json").read_text())["epsilons"]["0.02"]
    greedy = json.loads((recipe / "check-long" / "eval.json").read_text())
    versus = {(seed, s): comparison.compare(entry["scenarios"][s], greedy[seed][s])
              for seed, entry in played.items() for s in entry["scenarios"]}
    trap_better = [seed for seed in played if versus[seed, "trap"].word == "better"]
    assert len(trap_better) == 4
    assert (min(versus[seed, "trap"].difference for seed in trap_better),
            max(versus[seed, "trap"].difference for seed in trap_better)) == pytest.approx((0.075, 0.095))
    assert sum(played[seed]["scenarios"]["trap"]["success_rate"] >= 0.96 for seed in played) == 4
    assert played["seed_2"]["scenarios"]["trap"]["timeout_rate"] == 0.1
    assert not any(versus[seed, s].word == "better" for seed in played for s in ("circle_crossing", "random"))
    assert versus["seed_2", "circle_crossing"].difference == pytest.approx(-0.055)
    assert all(entry["scenarios"]["circle_crossing"]["success_rate"] < 0.95 for entry in played.values())

    def score(cells):
        return min(np.mean([c[s]["success_rate"] for s in c]) for c in cells)

    noisy_score = score([entry["scenarios"] for entry in played.values()])
    greedy_score = score([{s: greedy[seed][s] for s in played[seed]["scenarios"]} for seed in played])
    assert round(100 * (noisy_score - greedy_score), 1) == 0.9
    text = " ".join(document("studies/recipe/README.md").split())
    wall = json.loads((recipe / "check-noisy-long" / "eval.json").read_text())["train_wall_s"] / 60
    assert f"trained in one program in {wall:.1f} minutes, and 11 member-scenario cells behind" in text
    assert "against the previous recipe's 21" in text
    assert "lifts the score (the worst seed's mean) 0.9 points, under the 2" in text
    assert "in fewer than 87 training episodes in 100, and the trap in more than 99" in text
    assert "paired (+7.5 to +9.5 points), and four of five pass it in at least 96 episodes in 100" in text
    assert "seed 2 is 5.5 points lower on circle_crossing" in text and "behind in 11 of 35 cells" in text


def test_the_readme_names_the_packaged_members_as_their_provenance_does():
    # README.md, Quickstart: the packaged policies are members of the runs the results table measures.
    import json

    plan = json.loads((ROOT / "studies" / "final_look" / "plan.json").read_text())
    clean, noisy = (json.loads((ROOT / "jaxplan" / "deploy" / "pretrained" / name / "provenance.json").read_text())
                    for name in ("mixture-clean", "mixture-noisy"))
    runs = {p["run"] for p in plan["policies"]}
    assert clean["run"] in runs and noisy["run"] in runs and not clean["sensing"] and noisy["sensing"]
    text = " ".join(document("README.md").split())
    assert f"`pretrained:mixture-clean` (seed {clean['member']} of the run trained on the true state)" in text
    assert f"`pretrained:mixture-noisy` (seed {noisy['member']} of the run trained on the robot's own tracks" in text


def test_the_readmes_reading_of_the_sealed_look_equals_its_record():
    # README.md, Results ("What the look says") and Known limits.
    import json

    look = json.loads((ROOT / "studies" / "final_look" / "look" / "results.json").read_text())
    assert look["complete"] and look["episodes"] == 500
    verdicts = look["verdicts"]

    def seeds(level, scenario, words):
        return sum(cells[scenario]["word"] in words for cells in verdicts[level].values())

    quiet = ("crossing", "crossing_angle", "overtaking", "clutter")
    crowds_and_trap = ("circle_crossing", "random", "trap")
    for level in ("none", "low"):
        assert len(verdicts[level]) == 5
        assert all(seeds(level, s, ("as good",)) == 5 for s in quiet)
        assert all(seeds(level, s, ("behind",)) == 5 for s in crowds_and_trap)
    assert all(seeds("medium", s, ("as good", "better")) == 5 for s in (*quiet, "trap"))
    assert seeds("medium", "circle_crossing", ("behind",)) == 3 and seeds("medium", "random", ("behind",)) == 2
    assert seeds("high", "crossing_angle", ("better",)) == 5 and seeds("high", "trap", ("better",)) == 5
    assert seeds("high", "overtaking", ("behind",)) == 5
    # Known limits: without noise the crowds' failures are collisions and the trap's stalls.
    text = " ".join(document("README.md").split())
    clean = {label: m for label, m in look["results"]["none"].items() if "planner" not in m["source"]}
    assert sum(m["scenarios"][crowd]["outcomes"].count("T") for m in clean.values()
               for crowd in ("circle_crossing", "random")) == 3
    assert all("C" not in m["scenarios"]["trap"]["outcomes"] for m in clean.values())
    assert "random (collisions, but for three timeouts without noise) and in the trap (greedy stalls)" in text
    assert ("without noise, and at low noise, every seed is as good as the planners on crossing, crossing_angle, "
            "overtaking and clutter, and behind on circle_crossing, random and the trap") in text
    assert ("behind on the crowds on three seeds of five (circle_crossing) and two (random); at high noise every seed "
            "is better on crossing_angle and in the trap and behind on overtaking, the crowds split between better "
            "and behind, and seed 2 is behind on crossing and clutter, seed 3 on clutter") in text
    high = {s: [verdicts["high"][m][s]["word"] for m in sorted(verdicts["high"])] for s in look["scenarios"]}
    for crowd in ("circle_crossing", "random"):
        assert {"better", "behind"} <= set(high[crowd])
    assert [i for i, w in enumerate(high["crossing"]) if w == "behind"] == [2]
    assert [i for i, w in enumerate(high["clutter"]) if w == "behind"] == [2, 3]
    # "behind" with a rate above the best planner's: seed 0 on circle_crossing at medium.
    medium = look["results"]["medium"]
    best = max(m["scenarios"]["circle_crossing"]["success_rate"] for m in medium.values() if "planner" in m["source"])
    seed0 = next(label for label in verdicts["medium"] if label.endswith("seed0"))
    assert medium[seed0]["scenarios"]["circle_crossing"]["success_rate"] > best
    against = verdicts["medium"][seed0]["circle_crossing"]
    assert against["word"] == "behind" and against["difference"] > 0 and against["low"] < -0.03
    assert "so a seed can score above a planner and still be behind it (seed 0 on circle_crossing at medium)" in text
    # Known limits: the low level's crowds and trap, and overtaking at high, on every seed.
    assert all(w == "behind" for w in high["overtaking"]) and "at high noise every seed trails on overtaking" in text


def test_the_sealed_look_ran_once_on_the_root_of_its_plans_commit():
    # studies/final_look/README.md, "The look ran once".
    import json

    from jaxplan.evaluation import splits
    from studies.final_look import look as sealed

    record = json.loads((ROOT / "studies" / "final_look" / "look" / "results.json").read_text())
    commit = sealed.plan_commit(str(ROOT / "studies" / "final_look" / "plan.json"))
    lines = [json.loads(line) for line in (ROOT / "docs" / "test_split_log.jsonl").read_text().splitlines()]
    logged = [line for line in lines if line.get("sealed_plan_commit")]
    assert len(logged) == 1 and logged[0]["sealed_plan_commit"] == commit == record["plan_commit"]
    assert record["seed"] == logged[0]["test_seed"] == splits.sealed_root(commit) and record["complete"]
    assert logged[0]["date"] <= record["provenance"]["date"]  # on record before the first cell was written
    assert logged[0]["commit"] == commit and not logged[0]["dirty"]
    assert f"its\nplan committed in {commit[:7]}" in document("studies/final_look/README.md")
