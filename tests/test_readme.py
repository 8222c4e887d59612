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
    assert f"velocity obstacle's {pct(planner['circle_crossing']['success_rate'])} and over 99%" in text
    assert planner["random"]["success_rate"] > 0.99
    assert f"trap the velocity obstacle reaches {pct(planner['trap']['success_rate'])}" in text
    deviation = lambda s: np.mean([r["deviation_mean_m"] for r in s.values()])  # noqa: E731
    assert (f"{deviation(priced):.2f} m on average against the velocity obstacle's {deviation(planner):.2f} m"
            in text)
