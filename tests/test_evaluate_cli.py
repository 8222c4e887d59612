"""`python -m jaxplan.evaluate` end to end: a checkpoint and a planner, side by side, with videos,
on the validation split; the test split only when asked, and every such run logged."""

import dataclasses
import json
import os
import shutil

import chex
import jax
import numpy as np
import pytest
from PIL import Image

import jaxplan
from jaxplan.cli import evaluate
from jaxplan.deploy import methods
from jaxplan.deploy import run_policy as policy
from jaxplan.evaluation import planners, rollouts, splits, suite

# The tests sharing the tiny finished run (conftest.finished_run) go to one xdist worker, which builds it once.
pytestmark = pytest.mark.xdist_group("finished_run")

EPISODES = "8"  # as the tiny run's own end-of-run check, so both compile the same rollout


@pytest.fixture(scope="module")
def results_dir(finished_run, tmp_path_factory):
    out = str(tmp_path_factory.mktemp("eval"))
    code = evaluate.main(["--policy", finished_run, "--policy", "reference_follower", "--scenarios", "crossing",
                          "--episodes", EPISODES, "--video", "2", "--out", out])
    assert code == 0
    return out


def _read(folder):
    with open(os.path.join(folder, "results.json")) as f:
        return json.load(f)


def test_both_methods_side_by_side_with_the_deterministic_cases(results_dir, finished_run):
    results = _read(results_dir)
    assert results["split"] == "validation" and results["seed"] == splits.VALIDATION_SEED
    assert "test_seed" not in results and results["provenance"]["versions"]["jax"] == jax.__version__
    dqn = f"dqn:{os.path.basename(finished_run)}"
    assert set(results["methods"]) == {dqn, "reference_follower"}
    assert results["methods"][dqn]["reads"] == "80x80x3 image"  # from the observation space
    for method in results["methods"].values():
        r = method["scenarios"]["crossing"]
        assert r["episodes"] == 8 and r["decisions_per_s"] > 0
        assert r["success_rate"] + r["collision_rate"] + r["timeout_rate"] == pytest.approx(1.0)
        # Each episode's outcome in order, and the interval is Wilson's for that count: the two roots in p of
        # (rate - p)^2 = z^2 p (1 - p) / n, solved here apart from the code under test.
        assert len(r["outcomes"]) == 8 and r["outcomes"].count("S") == round(r["success_rate"] * 8)
        assert r["outcomes"].count("C") == round(r["collision_rate"] * 8)
        z2, n, rate = 1.959964**2, 8, r["success_rate"]
        roots = sorted(np.roots([1 + z2 / n, -(2 * rate + z2 / n), rate**2]).real)
        assert r["success_ci95"] == pytest.approx(roots, abs=1e-4)
        assert len(method["head_on_grid"]) == len(suite.HEAD_ON_SPEEDS) * len(suite.HEAD_ON_DELAYS)
    # No avoidance: the follower meets every exactly head-on ball.
    follower = results["methods"]["reference_follower"]
    assert {c["outcome"] for c in follower["head_on_grid"]} == {"collision"}
    assert results["methods"][dqn]["source"]["env_steps"] == 96
    with open(os.path.join(results_dir, "results.md")) as f:
        table = f.read()
    assert "### crossing" in table and "| reference_follower | true state |" in table
    assert "deterministic head-on cases" in table and "validation split" in table


def test_videos_open_back(results_dir):
    gifs = sorted(p for p in os.listdir(results_dir) if p.endswith(".gif"))
    assert len(gifs) == 2 * 2  # 2 per method
    for name in gifs:
        with Image.open(os.path.join(results_dir, name)) as image:
            assert image.size == (240, 240) and image.n_frames >= 2
    strips = [p for p in os.listdir(results_dir) if p.endswith("_filmstrip.png")]
    assert len(strips) == 2


def test_the_same_episodes_give_the_same_table(results_dir, tmp_path):
    # The crossing episodes differ from one another (start, goal, ball), so equal tables are not trivially equal.
    env, params = jaxplan.make("crossing")
    stats = jax.jit(lambda key: rollouts.rollout(env, params, planners.planner_policy(
        planners.reference_follower, params), key, 8))(splits.scenario_key("validation", "crossing"))
    assert len(set(np.round(np.asarray(stats.deviation_max), 6))) == 8
    again = str(tmp_path / "again")
    assert evaluate.main(["--policy", "reference_follower", "--scenarios", "crossing", "--episodes", EPISODES,
                          "--out", again]) == 0
    first = _read(results_dir)["methods"]["reference_follower"]["scenarios"]
    second = _read(again)["methods"]["reference_follower"]["scenarios"]
    for scenario in first:
        for key, value in first[scenario].items():
            if key != "decisions_per_s":  # a timing
                assert second[scenario][key] == value, (scenario, key)
    merged = str(tmp_path / "merged")
    assert evaluate.main(["--compare", os.path.join(again, "results.json"), os.path.join(results_dir, "results.json"),
                          "--out", merged]) == 0
    assert len(_read(merged)["methods"]) == 2


def test_a_cpu_checkpoint_evaluates_with_xla_convolutions_and_bfloat16(finished_run, tmp_path):
    # The params come from the params file and, for a run without one, from the whole checkpoint;
    # each is read into the tree of the network built here, which fails if the trees differ.
    patches = methods.learned_method(finished_run, conv_impl="patches")
    checkpoint_only = str(tmp_path / "checkpoint_only")
    shutil.copytree(finished_run, checkpoint_only, ignore=shutil.ignore_patterns("params"))
    chex.assert_trees_all_equal(policy.load(checkpoint_only, conv_impl="xla").params, patches.policy_params)
    chex.assert_trees_all_equal(methods.learned_method(finished_run, conv_impl="xla").policy_params,
                                patches.policy_params)
    env = jaxplan.make("crossing")[0]
    obs = jax.jit(jax.vmap(env.reset))(jax.random.split(jax.random.key(0), 4))[0]
    q = {}
    for impl, dtype in (("patches", "float32"), ("xla", "float32"), ("xla", "bfloat16")):
        run = policy.load(finished_run, conv_impl=impl, compute_dtype=dtype)
        chex.assert_trees_all_equal(run.params, patches.policy_params)
        q[impl, dtype] = np.asarray(jax.jit(run.trainer.network.apply)(run.params, obs))
    np.testing.assert_allclose(q["xla", "float32"], q["patches", "float32"], rtol=1e-4, atol=1e-5)
    np.testing.assert_allclose(q["xla", "bfloat16"], q["patches", "float32"], rtol=0.05, atol=1e-2)


def test_test_split_only_when_asked_and_every_look_logged(monkeypatch, tmp_path, finished_run):
    # Stubs stand in for the rollouts: this test draws no test episode, it checks the wiring and the log.
    asked = []
    monkeypatch.setattr(evaluate, "evaluate_scenario", lambda method, scenario, episodes, split: asked.append(
        split) or {"success_rate": 0.0, "collision_rate": 0.0})
    monkeypatch.setattr(evaluate, "head_on_grid", lambda method: [])
    monkeypatch.setattr(evaluate, "markdown", lambda results: "")
    monkeypatch.setattr(suite, "markdown", lambda results: "")
    log = str(tmp_path / "log.jsonl")
    common = ["--policy", "reference_follower", "--scenarios", "crossing,trap", "--episodes", "3", "--test-log", log]
    assert evaluate.main(common + ["--out", str(tmp_path / "validation")]) == 0
    assert asked == ["validation", "validation"] and not os.path.exists(log)
    assert evaluate.main(common + ["--split", "test", "--out", str(tmp_path / "test")]) == 0
    assert asked[2:] == ["test", "test"]
    assert evaluate.main(common + ["--split", "test", "--policy", finished_run, "--out", str(tmp_path / "t2")]) == 0
    with open(log) as f:
        looks = [json.loads(line) for line in f]
    assert len(looks) == 2 and looks[0]["test_seed"] == splits.TEST_SEED
    assert looks[0]["scenarios"] == ["crossing", "trap"] and looks[0]["episodes"] == 3
    assert [p["label"] for p in looks[1]["policies"]] == ["reference_follower", f"dqn:{os.path.basename(finished_run)}"]
    assert len(looks[1]["commit"]) == 40 and isinstance(looks[1]["dirty"], bool)
    assert _read(str(tmp_path / "test"))["test_seed"] == splits.TEST_SEED
    # Results of different splits never merge.
    code = evaluate.main(["--compare", str(tmp_path / "validation" / "results.json"),
                          str(tmp_path / "test" / "results.json"), "--out", str(tmp_path / "merged")])
    assert code == 2


def test_every_member_of_a_multi_seed_run_is_its_own_column(monkeypatch, tmp_path, finished_run):
    # A three-member run stands in for the tiny one-seed run: the same params under each seed index, as the
    # wiring (labels, sources, the refused repeat), not the rollouts, is what is checked here.
    real_load = policy.load
    loaded = []
    def three_members(run_dir, seed_index=0, **network):
        loaded.append(seed_index)
        return dataclasses.replace(real_load(run_dir, 0, **network), members=3)
    monkeypatch.setattr(policy, "load", three_members)
    monkeypatch.setattr(evaluate, "evaluate_scenario", lambda method, scenario, episodes, split: {
        "success_rate": method.source.get("seed_index", 0) / 4, "collision_rate": 0.0})
    monkeypatch.setattr(evaluate, "head_on_grid", lambda method: [])
    monkeypatch.setattr(evaluate, "markdown", lambda results: "")
    monkeypatch.setattr(suite, "markdown", lambda results: "")
    out = str(tmp_path / "seeds")
    assert evaluate.main(["--policy", finished_run, "--policy", "reference_follower", "--seed-index", "all",
                          "--scenarios", "crossing", "--episodes", "3", "--out", out]) == 0
    name = os.path.basename(finished_run)
    methods = _read(out)["methods"]
    assert list(methods) == [f"dqn:{name}/seed0", f"dqn:{name}/seed1", f"dqn:{name}/seed2", "reference_follower"]
    assert loaded == [0, 1, 2]
    assert [methods[f"dqn:{name}/seed{i}"]["scenarios"]["crossing"]["success_rate"] for i in range(3)] == [0, .25, .5]
    assert evaluate.main(["--policy", finished_run, "--policy", finished_run, "--seed-index", "1",
                          "--out", str(tmp_path / "twice")]) == 2
    # Merged with a look at another commit, each method keeps the provenance of the look that measured it.
    other = _read(out)
    other["provenance"] = {**other["provenance"], "commit": "0" * 40}
    other["methods"] = {"velocity_obstacle": other["methods"].pop("reference_follower")}
    os.makedirs(tmp_path / "other")
    with open(tmp_path / "other" / "results.json", "w") as f:
        json.dump(other, f)
    merged = str(tmp_path / "merged")
    assert evaluate.main(["--compare", os.path.join(out, "results.json"), str(tmp_path / "other" / "results.json"),
                          "--out", merged]) == 0
    commits = {label: m["provenance"]["commit"] for label, m in _read(merged)["methods"].items()}
    assert commits["velocity_obstacle"] == "0" * 40 and commits["reference_follower"] != "0" * 40
    assert len(commits) == 5


@pytest.mark.parametrize("seed_index", ["-1", "some"])
def test_a_bad_seed_index_is_refused(seed_index, capsys):
    with pytest.raises(SystemExit) as exit_:
        evaluate.main(["--policy", "reference_follower", "--seed-index", seed_index])
    assert exit_.value.code == 2 and "--seed-index" in capsys.readouterr().err


@pytest.mark.parametrize("argv, words", [
    (["--policy", "nowhere"], "is not a run folder (no config.json), a planner"),
    (["--policy", "reference_follower", "--scenarios", "moon"], "--scenarios"),
    (["--policy", "reference_follower", "--scenarios", "head_on_exact"], "--scenarios"),  # deterministic: the grid
    (["--policy", "reference_follower", "--episodes", "0"], "--episodes"),
    ([], "--policy"),
    (["--policy", "reference_follower", "--episodes", "10", "--video", "11"], "--video"),  # was capped silently
    (["--policy", "reference_follower", "--out", "/proc/jaxplan-results"], "/proc/jaxplan-results"),
    (["--compare", "/nonexistent/results.json"], "/nonexistent/results.json"),
    (["--compare", "/proc/version"], "/proc/version"),  # not JSON
])
def test_bad_arguments_are_one_line_exit_2(argv, words, capsys):
    assert evaluate.main(argv) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("error:") and words in err[0]


def test_a_bad_flag_value_is_one_line_exit_2(capsys):
    with pytest.raises(SystemExit) as exit_:
        evaluate.main(["--episodes", "many"])
    err = capsys.readouterr().err.strip().splitlines()
    assert exit_.value.code == 2 and len(err) == 1 and "--episodes" in err[0]
    assert np.all([("Traceback" not in line) for line in err])


def test_greedy_curve_plays_every_save_and_its_last_point_is_the_runs_own_check(finished_run, tmp_path, capsys):
    from jaxplan.training import checkpoint
    from studies.ablations import greedy_curve

    out = str(tmp_path / "curve.json")
    assert greedy_curve.main([finished_run, "--episodes", EPISODES, "--out", out]) == 0
    curve = _read_json(out)["runs"][finished_run]
    steps = checkpoint.params_steps(os.path.join(finished_run, "params"))
    assert curve["steps"] == steps and len(steps) >= 2
    rates = curve["seed_0"]["crossing"]
    assert len(rates) == len(steps) and all(0.0 <= r <= 1.0 for r in rates)
    # The last save, on the same validation episodes: the run's own end-of-run check, to the figure.
    assert rates[-1] == _read_json(os.path.join(finished_run, "eval.json"))["seed_0"]["crossing"]["success_rate"]
    assert greedy_curve.main([str(tmp_path), "--out", out]) == 2
    assert "not a run folder" in capsys.readouterr().err
    assert greedy_curve.main([finished_run, "--seeds", "1", "--out", out]) == 2
    assert "seed indices 0..0, got 1" in capsys.readouterr().err


def _read_json(path):
    with open(path) as f:
        return json.load(f)
