"""The README: its custom-environment example runs exactly as printed, and its figures equal their files."""

import pathlib
import re

import numpy as np

README = pathlib.Path(__file__).parent.parent / "README.md"


def _example() -> str:
    text = README.read_text()
    match = re.search(r"<!-- custom-env -->\s*```python\n(.*?)```", text, re.S)
    assert match, "README lost its custom-environment example"
    return match.group(1)


def test_custom_environment_example_runs():
    code = _example()
    assert len(code.strip().splitlines()) < 40
    namespace: dict = {}
    exec(compile(code, "README.md", "exec"), namespace)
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


def test_generated_blocks_equal_their_files():
    from jaxplan import report

    names = []
    for document in report.DOCUMENTS:
        text = (README.parent / document).read_text()
        names += [m["name"] for m in report.BLOCK.finditer(text)]
        fresh = report.regenerate(text)
        for old, new in zip(report.BLOCK.finditer(text), report.BLOCK.finditer(fresh)):
            assert old["body"] == new["body"], f"{document} block {old['name']} differs from its file: make readme"
    assert sorted(names) == sorted(report.BLOCKS), "every generator has one block, and every block a generator"


# Tables that define things (terms, names, files) rather than report measurements.
DESCRIPTIVE_TABLES = {"| term | value | why |", "| name | what |", "| file | what |", "| file | what | made by |",
                      "| guarantee | how | tested in |", "| field | what, per step |"}


def test_no_measured_figure_stands_outside_a_generated_block():
    from jaxplan import report

    text = report.BLOCK.sub("", README.read_text())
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

    ablations = README.parent / "docs" / "ablations"
    text = " ".join(README.read_text().split())

    def read(path):
        return json.loads((ablations / path).read_text())

    sweep = {row["label"]: row["mean_success"] for row in read("mixture_pqn_proximity/summary.json")["rows"]}
    alone = read("mixture_pqn_proximity/preset_alone/eval.json")
    planner = read("velocity_obstacle_suite/results.json")["methods"]["velocity_obstacle"]["scenarios"]
    priced = read("mixture_pqn_proximity/eval.json")["seed_1"]  # member 1: proximity_weight 4
    pct = lambda rate: f"{int(np.floor(round(100 * rate, 1) + 0.5))}%"  # noqa: E731  (halves round up, as written)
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

    from jaxplan import report

    docs = README.parent / "docs"
    text = " ".join(README.read_text().split())
    methods = json.loads((docs / "results.json").read_text())["methods"]
    evaluation = json.loads((docs / "runs" / "mixture-pqn" / "eval.json").read_text())
    seeds = [methods[f"pqn:mixture-pqn/seed{i}"]["scenarios"] for i in range(3)]
    vo = methods["velocity_obstacle"]["scenarios"]
    pct = lambda rate: f"{int(np.floor(round(100 * rate, 1) + 0.5))}"  # noqa: E731  (halves round up, as written)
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
