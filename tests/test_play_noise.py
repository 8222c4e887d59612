"""studies/recipe/play_noise.py: a run's members played epsilon-greedy on validation, each cell pairing with the
member's greedy play of the same episodes."""

import json
import os

import pytest

from jaxplan.deploy import methods
from jaxplan.evaluation import suite
from studies.recipe import play_noise

pytestmark = pytest.mark.xdist_group("finished_run")


def test_epsilon_zero_replays_the_greedy_episodes_and_the_record_names_its_play(finished_run, tmp_path):
    out = str(tmp_path / "noise")
    assert play_noise.main(["--run", finished_run, "--epsilon", "0", "--epsilon", "1", "--episodes", "6",
                            "--scenarios", "crossing", "--out", out]) == 0
    with open(os.path.join(out, "results.json")) as f:
        results = json.load(f)
    assert list(results["epsilons"]) == ["0.0", "1.0"] and results["split"] == "validation"
    greedy = suite.evaluate_scenario(methods.learned_method(finished_run, 0), "crossing", 6, "validation", speed=False)
    played = results["epsilons"]["0.0"]["seed_0"]
    assert played["scenarios"]["crossing"]["outcomes"] == greedy["outcomes"]  # the same episodes, the same play
    assert played["source"]["play_epsilon"] == 0.0
    assert results["epsilons"]["1.0"]["seed_0"]["source"]["play_epsilon"] == 1.0
    assert "provenance" in results


@pytest.mark.parametrize("argv, message", [
    (["--epsilon", "1.5"], "--epsilon must be in [0, 1], got 1.5"),
    (["--epsilon", "0.1", "--scenarios", "moon"], "--scenarios: unknown ['moon']"),
    (["--epsilon", "0.1", "--episodes", "1"], "--episodes must be >= 2, got 1"),
])
def test_bad_input_is_refused_in_one_line_before_any_episode(argv, message, tmp_path, capsys):
    assert play_noise.main(["--run", str(tmp_path), "--out", str(tmp_path / "out"), *argv]) == 2
    err = capsys.readouterr().err
    assert message in err and len(err.strip().splitlines()) == 1
    assert not os.path.exists(tmp_path / "out")
