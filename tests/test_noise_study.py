"""python -m studies.sensing.noise_study: the levels side by side, planners on tracks wherever noise is on."""

import dataclasses
import json
import os

import jax
import numpy as np
import pytest

from jaxplan.deploy import run_policy
from jaxplan.evaluation import splits
from jaxplan.world import sensing
from jaxplan.world.registry import make
from studies.sensing import noise_study


def test_the_study_writes_every_level_and_logs_a_test_look(tmp_path, capsys):
    out, log = tmp_path / "study", tmp_path / "log.jsonl"
    code = noise_study.main(["--policy", "velocity_obstacle", "--scenarios", "crossing", "--levels", "none,high",
                             "--episodes", "12", "--split", "test", "--test-log", str(log), "--out", str(out)])
    assert code == 0
    results = json.loads((out / "results.json").read_text())
    assert list(results["results"]) == ["none", "high"] and results["test_seed"] == splits.TEST_SEED
    none, high = (results["results"][level]["velocity_obstacle"] for level in ("none", "high"))
    assert none["reads"] == "true state" and high["reads"] == "tracked detections"
    assert none["scenarios"]["crossing"]["episodes"] == 12
    assert "### sensing: high" in (out / "results.md").read_text()
    assert os.path.getsize(out / "success_vs_noise.png") > 1000
    entry = json.loads(log.read_text().splitlines()[0])
    assert entry["scenarios"] == ["crossing"] and entry["policies"][0]["planner"] == "velocity_obstacle"


def test_every_level_sees_the_same_episodes():
    starts = {}
    for level in ("none", "high"):  # high has every field on
        env, params = make("random", **sensing.level_overrides(level))
        states = jax.jit(jax.vmap(env.reset_env, in_axes=(0, None)))(jax.random.split(jax.random.key(9), 64), params)
        starts[level] = [np.asarray(getattr(states, name)) for name in ("robot_pos", "goal", "obstacle_pos",
                                                                         "obstacle_vel", "obstacle_active")]
    for a, b in zip(starts["none"], starts["high"]):
        np.testing.assert_array_equal(a, b)


def test_bad_levels_and_scenarios_are_one_line_exit_2(tmp_path, capsys):
    assert noise_study.main(["--levels", "none,loud", "--out", str(tmp_path)]) == 2
    assert "unknown sensing level 'loud'" in capsys.readouterr().err
    assert noise_study.main(["--scenarios", "moon", "--out", str(tmp_path)]) == 2
    assert "--scenarios: unknown ['moon']" in capsys.readouterr().err


def test_the_chosen_member_is_read_from_the_runs_validation_check(tmp_path, capsys):
    def member(success: float) -> dict:
        return {"crossing": {"success_rate": success, "deviation_mean_m": 0.5}}

    (tmp_path / "config.json").write_text("{}")  # a run folder, as far as the choice looks
    (tmp_path / "eval.json").write_text(json.dumps({"split": "validation", "seed_0": member(0.8),
                                                    "seed_1": member(0.95), "seed_2": member(0.9)}))
    assert noise_study._member_index(str(tmp_path), "chosen") == 1
    assert noise_study._member_index(str(tmp_path), 2) == 2
    (tmp_path / "eval.json").unlink()
    with pytest.raises(ValueError, match="eval.json; give an index"):
        noise_study._member_index(str(tmp_path), "chosen")
    with pytest.raises(SystemExit) as exited:
        noise_study.main(["--seed-index", "best", "--out", str(tmp_path)])
    assert exited.value.code == 2
    assert "an integer >= 0 or one of chosen, ensemble, all, got 'best'" in capsys.readouterr().err
    assert noise_study.main(["--policy", str(tmp_path / "nowhere"), "--out", str(tmp_path)]) == 2
    # a mistyped run, not a missing eval.json
    assert "is not a run folder (no config.json), a planner" in capsys.readouterr().err


def test_every_member_plays_in_its_own_column(monkeypatch, tmp_path, finished_pqn_run):
    # The tiny one-seed run stands in for a three-member one (its params under each index): the columns, labels and
    # sources of `--seed-index all` are what is checked.
    real_load = run_policy.load
    monkeypatch.setattr(run_policy, "load", lambda run_dir, seed_index=0, **network: dataclasses.replace(
        real_load(run_dir, 0, **network), members=3))
    out = tmp_path / "members"
    assert noise_study.main(["--policy", finished_pqn_run, "--seed-index", "all", "--policy", "velocity_obstacle",
                             "--scenarios", "crossing", "--levels", "none", "--episodes", "2", "--out", str(out)]) == 0
    methods = json.loads((out / "results.json").read_text())["results"]["none"]
    name = os.path.basename(finished_pqn_run)
    assert list(methods) == [f"pqn:{name}/seed{i}" for i in range(3)] + ["velocity_obstacle"]
    assert [methods[f"pqn:{name}/seed{i}"]["source"]["seed_index"] for i in range(3)] == [0, 1, 2]
