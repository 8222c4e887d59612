"""`studies.report`'s verdicts on small hand-made results: a bar reads "reached" only where every part of it
holds, and the headline member is chosen from validation figures alone."""

import pytest

from studies import report

PROVENANCE = {"date": "2026-12-17T00:00:00+00:00", "commit": "a" * 40, "dirty": False,
              "machine": {"cpu": "cpu", "cores": 2, "devices": ["cpu:0"]},
              "versions": {"python": "3.11.7", "jax": "0.10.2"}}
SUITE = ["circle_crossing", "random", "clutter", "trap"]


def _scenario(rate, deviation, ci=0.02, episodes=500):
    # Episode i succeeds for the first round(rate * episodes) episodes: every method's successes nest, as on
    # shared episodes where the harder ones fail for everyone.
    wins = round(rate * episodes)
    return {"success_rate": rate, "success_ci95": [max(rate - ci, 0.0), min(rate + ci, 1.0)],
            "deviation_mean_m": deviation, "episodes": episodes, "outcomes": "S" * wins + "C" * (episodes - wins)}


def _results(members, velocity_obstacle):
    methods = {f"pqn:mixture-pqn/seed{i}": {
        "reads": "80x80x3 image", "scenarios": {s: _scenario(*values[s]) for s in SUITE},
        "source": {"run_dir": "runs/mixture-pqn", "seed_index": i, "train_wall_s": 3000.0}}
        for i, values in enumerate(members)}
    methods["velocity_obstacle"] = {"reads": "true state", "source": {"planner": "velocity_obstacle"},
                                    "scenarios": {s: _scenario(*velocity_obstacle[s]) for s in SUITE}}
    return {"split": "test", "seed": 1, "episodes": 500, "scenarios": SUITE, "methods": methods,
            "provenance": PROVENANCE}


def _records(validation_means, wall_s=3000.0):
    evaluation = {f"seed_{i}": {s: {"success_rate": mean, "deviation_mean_m": 0.5} for s in SUITE}
                  for i, mean in enumerate(validation_means)}
    return {"mixture-pqn": {"eval": {**evaluation, "train_wall_s": wall_s, "provenance": PROVENANCE}}}


EVERYWHERE_97 = {s: (0.97, 0.5) for s in SUITE}
VO = {s: (0.98, 0.6) for s in SUITE}


def _verdicts(text):
    return [line.split("**")[1] for line in text.splitlines() if line.startswith("- `")]


def test_the_headline_member_is_the_best_on_validation_not_on_test():
    # Seed 1 is best on the test split, seed 0 on validation: the choice is seed 0.
    better_on_test = {s: (0.99, 0.5) for s in SUITE}
    text = report.headline(_results([EVERYWHERE_97, better_on_test], VO), _records([0.9, 0.8]))
    assert "seed 0. The bars, for every member" in text
    assert "`pqn:mixture-pqn/seed0` (the headline member)" in text
    assert report.chosen_seed(_records([0.8, 0.9, 0.9])["mixture-pqn"]["eval"]) == 1  # ties: the first


def test_each_part_of_a_bar_can_miss_it():
    assert _verdicts(report.headline(_results([EVERYWHERE_97], VO), _records([0.9]))) == ["reached"]
    low_trap = {**EVERYWHERE_97, "trap": (0.89, 0.5, 0.2)}  # its wide interval still reaches the planner
    assert "floors (95% on circle_crossing, random and clutter, 90% on the trap) missed on trap 89.0%" in \
        report.headline(_results([low_trap], VO), _records([0.9]))
    behind = {**EVERYWHERE_97, "random": (0.95, 0.5, 0.01)}
    assert "behind on random 95.0%" in report.headline(_results([behind], VO), _records([0.9]))
    assert "random 95.0% [94.0, 96.0] against 98.0%, behind (-3.0 [" in report.headline(_results([behind], VO),
                                                                                       _records([0.9]))
    wide = {s: (0.97, 0.7) for s in SUITE}
    assert "(worse)" in report.headline(_results([wide], VO), _records([0.9]))
    slow = report.headline(_results([EVERYWHERE_97], VO), _records([0.9], wall_s=3700.0))
    for case in (low_trap, behind, wide):
        assert _verdicts(report.headline(_results([case], VO), _records([0.9]))) == ["missed"]
    assert _verdicts(slow) == ["missed"] and "61.7 of at most 60 minutes" in slow


def test_a_merged_comparison_names_each_look():
    results = _results([EVERYWHERE_97], VO)
    assert report._looks(results) == report.where(results)
    results["methods"]["velocity_obstacle"]["provenance"] = {**PROVENANCE, "commit": "b" * 40}
    results["methods"]["pqn:mixture-pqn/seed0"]["provenance"] = PROVENANCE
    looks = report._looks(results)
    assert looks.startswith("measured in pqn:mixture-pqn/seed0: ") and "commit bbbbbbbbbb" in looks


def _threshold_record(pqn_config, seconds=(30.0, 100.0)):
    import dataclasses

    from jaxplan.agents.config import TrainConfig
    from jaxplan.agents.presets import PRESETS

    def row(learner, algorithm, preset, config, s):
        return {"learner": learner, "algorithm": algorithm, "framework": "jax", "preset": preset, "config": config,
                "torso": "t", "flops_per_env_step": 1e6, "env_steps_to_threshold": 1000, "seconds_to_threshold": s,
                "seconds_to_threshold_no_compile": s - 1.0, "success_per_minute": 1.0, "estimate": False,
                "compile_s": 1.0, "seeds": [{"reached": True, "seconds_to_threshold": s}]}
    dqn = dataclasses.asdict(TrainConfig(**PRESETS["default"]))
    return {"provenance": PROVENANCE, "command": "c", "threshold": 0.95, "episodes": 200, "env": "crossing",
            "rows": [row("pqn:p", "pqn", "pqn", pqn_config, seconds[0]), row("dqn:d", "dqn", "default", dqn,
                                                                          seconds[1])]}


def test_a_threshold_row_is_its_preset_when_only_fields_added_since_are_missing():
    import dataclasses

    from jaxplan.agents.config import TrainConfig
    from jaxplan.agents.presets import PRESETS

    pqn = dataclasses.asdict(TrainConfig(**PRESETS["pqn"]))
    older = {k: v for k, v in pqn.items() if k not in ("params_ema", "teacher")}  # written before those fields
    text = report.threshold(_threshold_record(older))
    assert "| pqn:p (preset) |" in text
    assert "than the DQN default: 3.3x with setup included, reached (3.4x without)." in text
    changed = {**older, "learning_rate": pqn["learning_rate"] * 2}  # a preset's own value differs: not the preset
    text = report.threshold(_threshold_record(changed))
    assert "| pqn:p |" in text and "than the DQN default: not measured" in text
    text = report.threshold(_threshold_record(older, seconds=(40.0, 100.0)))
    assert "than the DQN default: 2.5x with setup included, missed (2.5x without)." in text


def _kept_sweep(folder, rates):
    """A hand-made kept sweep: `rates[label] = [per-seed {scenario: successes of 200}]`, settings of params_ema."""
    import json
    import os

    settings = [{"params_ema": float(label)} for label in rates]
    os.makedirs(folder)
    with open(os.path.join(folder, "sweep.json"), "w") as f:
        json.dump({"settings": settings}, f)
    for label, seeds in rates.items():
        name = f"params_ema={float(label):g}"
        os.makedirs(os.path.join(folder, "settings", name))
        evaluation = {"provenance": PROVENANCE}
        for i, counts in enumerate(seeds):
            evaluation[f"seed_{i}"] = {s: {"success_rate": n / 200, "episodes": 200,
                                           "outcomes": "S" * n + "C" * (200 - n)} for s, n in counts.items()}
        with open(os.path.join(folder, "settings", name, "eval.json"), "w") as f:
            json.dump(evaluation, f)


def _planners(counts):
    return {"methods": {"velocity_obstacle": {"source": {"planner": "velocity_obstacle"}, "scenarios": {
        s: {"success_rate": n / 200, "episodes": 200, "outcomes": "S" * n + "T" * (200 - n)}
        for s, n in counts.items()}}}}


def test_the_sweep_rule_keeps_the_recipe_unless_the_worst_seed_gains_two_points(tmp_path, monkeypatch):
    from jaxplan.agents.presets import PRESETS

    monkeypatch.setitem(report.SOURCES, "recipe_sweeps", str(tmp_path))
    recipe = [{"trap": 190, "random": 180}, {"trap": 100, "random": 180}]  # scores: worst seed's mean 70.0%
    # A candidate whose mean is higher but whose worst seed gains only 1.5 points: the recipe stays.
    _kept_sweep(tmp_path / "a", {"0": recipe, "0.99": [{"trap": 200, "random": 200}, {"trap": 106, "random": 180}]})
    text = report.recipe_sweep("a", PRESETS["mixture-pqn"], None)
    assert "params_ema=0 (the recipe)" in text and "**The recipe stays**" in text and "71.5" in text
    # Two points exactly: it replaces the recipe.
    _kept_sweep(tmp_path / "b", {"0": recipe, "0.99": [{"trap": 190, "random": 180}, {"trap": 108, "random": 180}]})
    text = report.recipe_sweep("b", PRESETS["mixture-pqn"], _planners({"trap": 200, "random": 190}))
    assert "**params_ema=0.99 replaces the recipe**: its score is 72.0% against the recipe's 70.0%" in text
    # Against the planner, paired: seed 0 trails by ten episodes in the trap and by ten on random: behind on both.
    assert "| params_ema=0.99 | seed 0 | 0 | trap (behind (-5.0 [" in text
    # Against the recipe seed by seed: only seed 1's trap differs, by eight episodes in 400 pooled.
    assert "| params_ema=0.99 | better (+2.0 [" in text


def test_sweep_scores_within_half_a_point_tie_and_the_higher_mean_wins(tmp_path, monkeypatch):
    from jaxplan.agents.presets import PRESETS

    monkeypatch.setitem(report.SOURCES, "recipe_sweeps", str(tmp_path))
    recipe = [{"trap": 100, "random": 100}, {"trap": 100, "random": 100}]  # score 50.0%
    # 0.99 scores 60.0% with a mean of 60.0%; 0.999 scores 59.75% (a tie) with a mean of 69.9%: 0.999 wins.
    _kept_sweep(tmp_path / "c", {"0": recipe, "0.99": [{"trap": 120, "random": 120}] * 2,
                                 "0.999": [{"trap": 119, "random": 120}, {"trap": 200, "random": 120}]})
    assert "**params_ema=0.999 replaces the recipe**: its score is 59.7% against" in \
        report.recipe_sweep("c", PRESETS["mixture-pqn"], None)


def test_a_sweep_of_a_knob_that_shapes_the_program_reads_one_program_per_part(tmp_path, monkeypatch):
    import json
    import os

    from jaxplan.agents.presets import PRESETS

    monkeypatch.setitem(report.SOURCES, "recipe_sweeps", str(tmp_path))
    recipe = [{"trap": 190, "random": 180}, {"trap": 100, "random": 180}]  # score 70.0%
    parts = {491_520: recipe, 983_040: [{"trap": 190, "random": 180}, {"trap": 110, "random": 180}],
             1_966_080: [{"trap": 200, "random": 200}, {"trap": 104, "random": 180}]}
    for steps, seeds in parts.items():
        part = tmp_path / "d" / str(steps)
        _kept_sweep(part, {"0": seeds})
        with open(os.path.join(part, "settings", "params_ema=0", "config.json"), "w") as f:
            json.dump({"run_dir": f"sweeps/x-{steps}/settings/params_ema=0", "total_env_steps": steps,
                       "params_ema": 0.0}, f)
    text = report.recipe_sweep("d", PRESETS["mixture-pqn"], None)
    # A stray folder without a sweep.json is not a part; parts that differ in no config field are refused.
    (tmp_path / "d" / "notes").mkdir()
    assert report.recipe_sweep("d", PRESETS["mixture-pqn"], None) == text
    # The parts in the order of their step counts, the recipe's own count the control, each labelled by it.
    assert text.index("total_env_steps=491520 params_ema=0 (the recipe)") \
        < text.index("total_env_steps=983040 params_ema=0 |") < text.index("total_env_steps=1966080 params_ema=0 |")
    # 983,040 steps: the worst seed gains 2.5 points (72.5% against 70.0%): it replaces the recipe; the longest run's
    # higher mean does not count, its worst seed gains 1.0.
    assert "**total_env_steps=983040 params_ema=0 replaces the recipe**: its score is 72.5% against the recipe's " \
           "70.0%" in text
    for steps in parts:
        path = tmp_path / "d" / str(steps) / "settings" / "params_ema=0" / "config.json"
        path.write_text(json.dumps({**json.loads(path.read_text()), "total_env_steps": 491_520}))
    with pytest.raises(ValueError, match="must differ in numeric config fields"):
        report.recipe_sweep("d", PRESETS["mixture-pqn"], None)


def test_candidates_rank_by_scenarios_as_good_then_by_mean():
    def entry(counts, source=None, reads="80x80x3 image of the tracks"):
        return {"source": source or {}, "reads": reads, "scenarios": {
            s: {"success_rate": n / 200, "episodes": 200, "outcomes": "S" * n + "C" * (200 - n)}
            for s, n in counts.items()}}

    planner = entry({"trap": 190, "random": 190}, {"planner": "dynamic_window"}, "tracks")
    # a: as good on both (level with the planner); b: better on random, behind in the trap, a higher mean.
    studies = {"one": {"scenarios": ["trap", "random"], "episodes": 200, "provenance": PROVENANCE,
                       "results": {"medium": {"a": entry({"trap": 190, "random": 190}),
                                              "b": entry({"trap": 170, "random": 200}),
                                              "raw": entry({"trap": 200, "random": 200}, reads="reports")}}}}
    rows = report._ranked(studies, {"dynamic_window": planner}, "medium")
    assert [r["label"] for r in rows] == ["a", "b"]  # the one reading raw reports is no candidate
    assert rows[0]["words"] == {"trap": "as good", "random": "as good"}
    assert rows[1]["words"] == {"trap": "behind", "random": "better"} and rows[1]["reached"] == ["random"]


def _check(folder, seeds, wall_s):
    """A hand-made check run's eval.json: `seeds` = [per-seed {scenario: successes of 200}]."""
    import json
    import os

    os.makedirs(folder)
    evaluation = {"provenance": PROVENANCE, "train_wall_s": wall_s}
    for i, counts in enumerate(seeds):
        evaluation[f"seed_{i}"] = {s: {"success_rate": n / 200, "episodes": 200,
                                       "outcomes": "S" * n + "C" * (200 - n)} for s, n in counts.items()}
    with open(os.path.join(folder, "eval.json"), "w") as f:
        json.dump(evaluation, f)


def test_the_bar_needs_every_seed_at_95_and_as_good_as_the_planners_within_the_hour(tmp_path, monkeypatch):
    monkeypatch.setitem(report.SOURCES, "recipe_checks", str(tmp_path))
    planner = _planners({"trap": 196, "random": 196})
    # Every seed at 98%, two episodes ahead of the planner: met.
    _check(tmp_path / "met", [{"trap": 196, "random": 196}] * 2, 3000.0)
    assert "The bar: **met** (every seed at 95% or more everywhere; every seed as good as the planners " \
           "everywhere; trained in 50.0 of 60 minutes)" in report.recipe_check("met", planner)
    # One seed at 94.5% in the trap: missed on that cell, and it is also behind the planner paired (-3.5 points).
    _check(tmp_path / "low", [{"trap": 196, "random": 196}, {"trap": 189, "random": 196}], 3000.0)
    text = report.recipe_check("low", planner)
    assert "| seed 1 | 94.5 (under 95) | 98.0 |" in text
    assert "The bar: **missed** (1 seed-scenario cell(s) under 95%; 1 seed-scenario cell(s) behind a planner;" in text
    # At 95.5% everywhere the cells pass 95% but trail a 98% planner by 2.5 points: behind, paired, so missed.
    _check(tmp_path / "close", [{"trap": 191, "random": 191}] * 2, 3000.0)
    assert "every seed at 95% or more everywhere; 4 seed-scenario cell(s) behind a planner" in \
        report.recipe_check("close", planner)
    # Everything else met, but 61 minutes of training: missed.
    _check(tmp_path / "slow", [{"trap": 196, "random": 196}] * 2, 3660.0)
    assert "The bar: **missed** (every seed at 95% or more everywhere; every seed as good as the planners " \
           "everywhere; trained in 61.0 of 60 minutes)" in report.recipe_check("slow", planner)
    assert "Not yet run" in report.recipe_check("none", planner)


def test_the_per_scenario_curves_weigh_the_last_quarter_by_episodes_and_find_the_trap(tmp_path):
    fields = ["env_steps", "seed", "epsilon", "episodes/trap", "success_rate/trap", "episodes/random",
              "success_rate/random"]
    rows = [[100, 0, 0.5, 10, 0.5, 4, 1.0], [200, 0, 0.1, 10, 0.9, 0, ""], [310, 0, 0.02, 30, 0.6, 2, 0.5],
            [400, 0, 0.02, 10, 1.0, 2, 1.0], [100, 1, 0.5, 5, 0.2, 1, 0.0], [400, 1, 0.02, 5, 0.4, 1, 1.0]]
    path = tmp_path / "metrics.csv"
    path.write_text("\n".join(",".join(map(str, r)) for r in [fields, *rows]) + "\n")
    text = report._component_curves(str(path))
    # Seed 0's last quarter (env steps above 300): 30 trap episodes at 60% and 10 at 100% are 70% (not the logs'
    # mean, 80%); random 75%; its trap first reached 80% at env step 200.
    assert "| seed 0 | 70.0 | 75.0 | 200 (epsilon 0.10) |" in text
    assert "| seed 1 | 40.0 | 100.0 | never |" in text
    (tmp_path / "plain.csv").write_text("env_steps,seed\n100,0\n")
    assert report._component_curves(str(tmp_path / "plain.csv")) == ""


def test_the_noisy_half_needs_every_member_as_good_as_every_tracked_planner(tmp_path, monkeypatch):
    import json

    monkeypatch.setitem(report.SOURCES, "recipe_checks", str(tmp_path))

    def cell(n, fail="C"):
        return {"success_rate": n / 200, "episodes": 200, "outcomes": "S" * n + fail * (200 - n)}

    def record(members):
        methods = {f"pqn:r/seed{i}": {"source": {"seed_index": i}, "scenarios": {"trap": cell(n)}}
                   for i, n in enumerate(members)}
        methods |= {"vortex_field": {"source": {"planner": "vortex_field"}, "scenarios": {"trap": cell(190, "T")}},
                    "dynamic_window": {"source": {"planner": "dynamic_window"}, "scenarios": {"trap": cell(180, "T")}}}
        return {"provenance": PROVENANCE, "episodes": 200, "scenarios": ["trap"],
                "levels": {"medium": {"sensing_latency": 2}}, "results": {"medium": methods}}

    (tmp_path / "ok").mkdir()
    (tmp_path / "ok" / "results.json").write_text(json.dumps(record([192, 190])))
    text = report.recipe_noisy_check("ok")
    # Each member meets its strictest planner, vortex_field (190 of 200), not the weaker dynamic window.
    assert "against vortex_field" in text and "against dynamic_window" not in text
    assert "**met: every member as good as every tracked planner on every scenario**" in text
    (tmp_path / "bad").mkdir()
    (tmp_path / "bad" / "results.json").write_text(json.dumps(record([192, 182])))
    assert "**missed: 1 member-scenario cell(s) behind a tracked planner**" in report.recipe_noisy_check("bad")


def test_the_headline_from_the_sealed_look_shows_every_member_with_its_word(monkeypatch):
    from studies.final_look import look

    def cell(n, fail="C"):
        return {"success_rate": n / 200, "episodes": 200, "outcomes": "S" * n + fail * (200 - n)}

    def planner(name, counts):
        return {"source": {"planner": name}, "reads": "true state", "scenarios": {s: cell(n, "T") for s, n in
                                                                                  counts.items()}}

    def member(run, seed, counts):
        return {"source": {"run_dir": run, "seed_index": seed}, "reads": "image",
                "scenarios": {s: cell(n) for s, n in counts.items()}}

    planners = {"dynamic_window": planner("dynamic_window", {"trap": 200, "random": 190}),
                "velocity_obstacle": planner("velocity_obstacle", {"trap": 150, "random": 198})}
    record = {"seed": 77, "plan_commit": "c" * 40, "episodes": 200, "scenarios": ["trap", "random"],
              "levels": {"none": {}, "medium": {"sensing_position_noise": 0.12}}, "provenance": PROVENANCE,
              "results": {"none": {**planners, "pqn:check/seed1": member("studies/recipe/check", 1,
                                                                         {"trap": 200, "random": 199}),
                                   "pqn:check/seed0": member("studies/recipe/check", 0, {"trap": 190, "random": 160})},
                          "medium": {**planners}}}
    record["verdicts"] = look.verdicts(record)
    text = report.look_headline(record, [{"test_seed": 77}, {"test_seed": 5}])
    assert "root 77, read 1 time by the test log" in text and "plan committed at cccccccccc" in text
    # Seeds in order beside the best planner of each scenario; seed 0 is 10 episodes behind dynamic_window in the
    # trap (behind), seed 1 level with it (as good; the interval cannot clear 0 at a tie); on random the strictest
    # planner is velocity_obstacle at 99.0%.
    assert "| scenario | best planner | seed 0 | seed 1 | mean |" in text
    assert "| trap | 100.0 (dynamic_window) | 95.0 behind | 100.0 as good | 97.5 |" in text
    assert "| random | 99.0 (velocity_obstacle) | 80.0 behind | 99.5 as good | 89.8 |" in text
    assert "(0 better, 2 as good, 2 behind of 4 member-scenario comparisons)" in text
    assert "paired over the same episodes (Newcombe's square-and-add interval)." in text and "unpaired" not in text
    assert "**Sensing level medium**: the planners alone, no learned policy was planned here." in text
    assert "every member (reading image, exact without noise), against the planners reading true " \
           "state (" in text
    # A second run at medium gets its own table; the switch in BLOCKS takes the look only once it is complete.
    record["results"]["medium"]["pqn:noisy/seed0"] = member("studies/recipe/noisy", 0, {"trap": 200, "random": 120})
    record["verdicts"] = look.verdicts(record)
    text = report.look_headline(record, [])
    assert "**Sensing level medium**: `studies/recipe/noisy`" in text and "read 0 times" in text
    assert "| random | 99.0 (velocity_obstacle) | 60.0 behind | 60.0 |" in text
    records = {"final_look": {**record, "complete": False}}
    monkeypatch.setattr(report, "load_if_made", lambda name: records.get(name))
    monkeypatch.setattr(report, "load", lambda name: records[name] if name in records else [])
    monkeypatch.setattr(report, "headline_table", lambda *args: "the development table")
    assert report.BLOCKS["headline-table"]() == "the development table"
    records["final_look"]["complete"] = True
    assert report.BLOCKS["headline-table"]().startswith("From the sealed final look")
    record["verdicts"]["medium"]["pqn:noisy/seed0"]["trap"]["paired"] = False  # no real look has such a cell
    with pytest.raises(ValueError, match="a comparison is unpaired"):
        report.look_headline(record, [])


def test_play_noise_pairs_each_seed_with_its_greedy_play_and_the_planners(tmp_path, monkeypatch):
    import json

    monkeypatch.setitem(report.SOURCES, "recipe_checks", str(tmp_path))
    _check(tmp_path / "greedy", [{"trap": 180, "random": 196}], 3000.0)  # greedy: 20 trap episodes lost

    def cell(outcomes):
        return {"success_rate": outcomes.count("S") / len(outcomes), "episodes": len(outcomes), "outcomes": outcomes}

    # With noise the trap's first 196 episodes pass (16 more than greedy, none lost), and random loses 4 of its 196.
    noisy = {"seed_0": {"source": {"play_epsilon": 0.02},
                        "scenarios": {"trap": cell("S" * 196 + "T" * 4), "random": cell("S" * 192 + "C" * 8)}}}
    (tmp_path / "noise").mkdir()
    (tmp_path / "noise" / "results.json").write_text(json.dumps(
        {"run": "r", "episodes": 200, "scenarios": ["trap", "random"], "split": "validation",
         "epsilons": {"0.02": noisy}, "provenance": PROVENANCE}))
    text = report.recipe_play_noise("noise", "greedy", _planners({"trap": 196, "random": 196}))
    assert "| seed 0 | 98.0 (better (+8.0 [" in text  # paired on the same episodes: 16 gained, none lost
    assert "96.0 (behind (-2.0 [" in text  # 4 lost, none gained: the interval's lower end under -3 points
    # Random at 96% is above 95% but four episodes behind a 98% planner, paired: behind.
    assert "At epsilon 0.02: 0 seed-scenario cell(s) under 95%; 1 seed-scenario cell(s) behind" in text
    # Scores: greedy (90.0 + 98.0) / 2 = 94.0, noisy (98.0 + 96.0) / 2 = 97.0: 3 points above, so it replaces.
    assert "By the rule: **epsilon 0.02 at play replaces greedy play**: its score (the worst seed's mean) is " \
           "97.0% against greedy play's 94.0%." in text
    noisy["seed_0"]["scenarios"]["trap"] = cell("S" * 192 + "T" * 8)  # (96 + 96) / 2: exactly 2 points up, replaces
    (tmp_path / "noise" / "results.json").write_text(json.dumps(
        {"run": "r", "episodes": 200, "scenarios": ["trap", "random"], "split": "validation",
         "epsilons": {"0.02": noisy}, "provenance": PROVENANCE}))
    assert "**epsilon 0.02 at play replaces greedy play**: its score (the worst seed's mean) is 96.0%" in \
        report.recipe_play_noise("noise", "greedy", None)
    noisy["seed_0"]["scenarios"]["trap"] = cell("S" * 190 + "T" * 10)  # (95 + 96) / 2: 1.5 points up, greedy stays
    (tmp_path / "noise" / "results.json").write_text(json.dumps(
        {"run": "r", "episodes": 200, "scenarios": ["trap", "random"], "split": "validation",
         "epsilons": {"0.02": noisy}, "provenance": PROVENANCE}))
    assert "**greedy play stays**: its score (the worst seed's mean) is 95.5%" in \
        report.recipe_play_noise("noise", "greedy", None)
    assert "Not yet run" in report.recipe_play_noise("missing", "greedy", None)


def test_the_test_log_counts_each_roots_reads_and_names_every_policy():
    read = {"date": "2026-12-18T10:00:00+00:00", "commit": "b" * 40, "dirty": False, "test_seed": 7,
            "episodes": 200, "scenarios": ["trap"], "policies": [{"label": "pqn:run/seed1"}, {"label": "vortex_field"}]}
    sealed = {"date": "2026-12-24T05:00:00+00:00", "commit": "c" * 40, "dirty": False, "test_seed": 9,
              "sealed_plan_commit": "c" * 40, "episodes": 500, "scenarios": ["trap", "random"],
              # the look's line: learned policies by their source, planners by their names
              "policies": [{"label": "pqn:check/seed0", "run_dir": "r"}, "dynamic_window"]}
    entries = [read, {"note_on": read["date"], "read_and_after": "the first look."}, dict(read, dirty=True),
               {"retired": True, "test_seed": 7, "date": "2026-12-22", "note": "retired for every claim"}, sealed]
    text = report.test_log(entries)
    assert "- Test root 7: **2 read(s)** on record; retired for every claim (2026-12-22)" in text
    assert "pqn:run/seed1, vortex_field on 1 scenario(s), 200 episodes each. This read: the first look." in text
    assert "with uncommitted changes: pqn:run/seed1" in text
    assert "- Test root 9: **1 read(s)** on record; in use" in text
    assert "commit cccccccccc: pqn:check/seed0, dynamic_window on 2 scenario(s), 500 episodes each." in text
    assert set(report.test_reads(entries)) == {7, 9} and not report.test_reads(entries)[9]["retired"]
