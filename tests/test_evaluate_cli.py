"""`python -m jaxplan.evaluate` end to end: a checkpoint and a planner, side by side, with videos."""

import json
import os

import numpy as np
import pytest
from PIL import Image

from jaxplan import evaluate


@pytest.fixture(scope="module")
def results_dir(finished_run, tmp_path_factory):
    out = str(tmp_path_factory.mktemp("eval"))
    code = evaluate.main(["--policy", finished_run, "--policy", "reference_follower", "--scenarios",
                          "head_on_exact", "--episodes", "6", "--video", "2", "--out", out])
    assert code == 0
    return out


def test_both_methods_side_by_side_with_the_grid(results_dir, finished_run):
    with open(os.path.join(results_dir, "results.json")) as f:
        results = json.load(f)
    dqn = f"dqn:{os.path.basename(finished_run)}"
    assert set(results["methods"]) == {dqn, "reference_follower"}
    for method in results["methods"].values():
        r = method["scenarios"]["head_on_exact"]
        assert r["episodes"] == 6 and r["decisions_per_s"] > 0
        assert r["success_rate"] + r["collision_rate"] + r["timeout_rate"] == pytest.approx(1.0)
        low, high = r["success_ci95"]
        assert low <= r["success_rate"] <= high
        assert len(method["head_on_grid"]) == len(evaluate.HEAD_ON_SPEEDS) * len(evaluate.HEAD_ON_DELAYS)
    # No avoidance: the follower meets every exactly head-on ball.
    follower = results["methods"]["reference_follower"]
    assert follower["scenarios"]["head_on_exact"]["collision_rate"] == 1.0
    assert {c["outcome"] for c in follower["head_on_grid"]} == {"collision"}
    assert results["methods"][dqn]["source"]["env_steps"] == 96
    with open(os.path.join(results_dir, "results.md")) as f:
        table = f.read()
    assert "### head_on_exact" in table and "| reference_follower | true state |" in table and "head-on grid" in table


def test_videos_open_back(results_dir):
    gifs = sorted(p for p in os.listdir(results_dir) if p.endswith(".gif"))
    assert len(gifs) == 2 * 2  # 2 per method
    for name in gifs:
        with Image.open(os.path.join(results_dir, name)) as image:
            assert image.size == (240, 240) and image.n_frames >= 2
    strips = [p for p in os.listdir(results_dir) if p.endswith("_filmstrip.png")]
    assert len(strips) == 2


def test_the_same_seeds_give_the_same_table(results_dir, tmp_path):
    again = str(tmp_path / "again")
    assert evaluate.main(["--policy", "reference_follower", "--scenarios", "head_on_exact",
                          "--episodes", "6", "--out", again]) == 0
    with open(os.path.join(results_dir, "results.json")) as f:
        first = json.load(f)["methods"]["reference_follower"]["scenarios"]
    with open(os.path.join(again, "results.json")) as f:
        second = json.load(f)["methods"]["reference_follower"]["scenarios"]
    for scenario in first:
        for key, value in first[scenario].items():
            if key != "decisions_per_s":  # a timing
                assert second[scenario][key] == value, (scenario, key)
    merged = str(tmp_path / "merged")
    assert evaluate.main(["--compare", os.path.join(again, "results.json"), os.path.join(results_dir, "results.json"),
                          "--out", merged]) == 0
    with open(os.path.join(merged, "results.json")) as f:
        assert len(json.load(f)["methods"]) == 2


@pytest.mark.parametrize("argv, words", [
    (["--policy", "nowhere"], "neither a planner"),
    (["--policy", "reference_follower", "--scenarios", "moon"], "--scenarios"),
    (["--policy", "reference_follower", "--episodes", "0"], "--episodes"),
    ([], "--policy"),
])
def test_bad_arguments_are_one_line_exit_2(argv, words, capsys):
    assert evaluate.main(argv) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("error:") and words in err[0]
    assert np.all([("Traceback" not in line) for line in err])
