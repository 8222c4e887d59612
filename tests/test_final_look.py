"""The sealed final look (studies.final_look.look): a root from its plan's commit, logged first, taken once,
continued (not retaken) when cut short."""

import json
import os
import subprocess

import pytest

from jaxplan.evaluation import comparison, splits
from studies.final_look import look


def test_the_sealed_root_comes_from_the_commit_alone():
    a, b = "a" * 40, "0123456789abcdef0123456789abcdef01234567"
    assert splits.sealed_root(a) == splits.sealed_root(a) != splits.sealed_root(b)
    assert 0 <= splits.sealed_root(b) < 2**31
    assert splits.root(splits.SEALED + a) == splits.sealed_root(a)
    assert splits.sealed_root(a) not in (splits.VALIDATION_SEED, splits.TEST_SEED, *splits.RETIRED_TEST_SEEDS)
    for bad in ("abc", "A" * 40, "g" * 40):
        with pytest.raises(ValueError, match="40 lowercase hex digits"):
            splits.sealed_root(bad)
    with pytest.raises(ValueError, match="sealed:<plan commit>"):
        splits.root("final")


def _git(folder, *args):
    subprocess.run(["git", "-c", "user.name=look", "-c", "user.email=look@example.com", *args], cwd=folder,
                   check=True, capture_output=True)


def _plan(folder, run_dir):
    plan = {"policies": [{"run": run_dir, "member": 0, "recipe": "a tiny run"}], "planners": ["velocity_obstacle"],
            "scenarios": ["crossing"], "levels": ["none", "medium"], "episodes": 4,
            "rule": {"margin": comparison.MARGIN, "words": "better, as good, behind"},
            "command": "python -m studies.final_look.look"}
    path = os.path.join(folder, "plan.json")
    with open(path, "w") as f:
        json.dump(plan, f)
    _git(folder, "init", "-q")
    _git(folder, "add", "plan.json")
    _git(folder, "commit", "-qm", "the plan")
    return path


def test_the_look_is_logged_first_taken_once_and_continued_when_cut_short(finished_pqn_run, tmp_path, capsys):
    plan = _plan(str(tmp_path), finished_pqn_run)
    out, log = str(tmp_path / "look"), str(tmp_path / "log.jsonl")
    assert look.main(["--plan", plan, "--out", out, "--test-log", log]) == 0
    commit = subprocess.run(["git", "log", "-1", "--format=%H"], cwd=tmp_path, capture_output=True,
                            text=True).stdout.strip()
    with open(log) as f:
        lines = [json.loads(line) for line in f]
    assert len(lines) == 1 and lines[0]["sealed_plan_commit"] == commit
    assert lines[0]["test_seed"] == splits.sealed_root(commit)
    with open(os.path.join(out, "results.json")) as f:
        results = json.load(f)
    assert results["complete"] and results["split"] == "sealed:" + commit
    assert results["seed"] == splits.sealed_root(commit)
    member = next(label for label in results["results"]["none"] if label != "velocity_obstacle")
    for level in ("none", "medium"):
        cell = results["results"][level][member]["scenarios"]["crossing"]
        assert len(cell["outcomes"]) == 4
        planner = results["results"][level]["velocity_obstacle"]
        assert planner["source"]["planner"] == "velocity_obstacle"
        word = results["verdicts"][level][member]["crossing"]
        expected = comparison.compare(cell, planner["scenarios"]["crossing"])
        assert word["word"] == expected.word and word["low"] == expected.low and word["planner"] == "velocity_obstacle"
    assert "sealed look of plan" in capsys.readouterr().out

    # A second look of the same plan is refused, and logs nothing.
    assert look.main(["--plan", plan, "--out", out, "--test-log", log]) == 2
    assert "a sealed look runs once" in capsys.readouterr().err
    # Cut short after the learned member: the planner's cells are missing; it continues, on the same episodes.
    first = results["results"]["none"]["velocity_obstacle"]["scenarios"]["crossing"]
    for level in ("none", "medium"):
        del results["results"][level]["velocity_obstacle"]
    results["complete"] = False
    with open(os.path.join(out, "results.json"), "w") as f:
        json.dump(results, f)
    assert look.main(["--plan", plan, "--out", out, "--test-log", log]) == 0
    with open(os.path.join(out, "results.json")) as f:
        again = json.load(f)
    assert again["results"]["none"]["velocity_obstacle"]["scenarios"]["crossing"]["outcomes"] == first["outcomes"]
    with open(log) as f:
        assert len(f.readlines()) == 1


def test_a_plan_changed_after_its_commit_is_refused(finished_pqn_run, tmp_path, capsys):
    plan = _plan(str(tmp_path), finished_pqn_run)
    with open(plan, "a") as f:
        f.write("\n")
    assert look.main(["--plan", plan, "--out", str(tmp_path / "o"), "--test-log", str(tmp_path / "log")]) == 2
    assert "uncommitted changes: commit the plan before the look" in capsys.readouterr().err
    assert not os.path.exists(tmp_path / "log")


def test_a_look_keeps_to_its_record_its_log_and_what_it_started_with(finished_pqn_run, tmp_path, capsys):
    plan = _plan(str(tmp_path), finished_pqn_run)
    out, log = tmp_path / "look", tmp_path / "log.jsonl"
    # Another look's record in the folder is never overwritten.
    out.mkdir()
    (out / "results.json").write_text(json.dumps({"split": "sealed:" + "b" * 40, "complete": True}))
    assert look.main(["--plan", plan, "--out", str(out), "--test-log", str(log)]) == 2
    assert "holds the record of another look" in capsys.readouterr().err and not log.exists()
    # This plan's unfinished record, under a log that never held it: refused (a look continues with its own log).
    commit = look.plan_commit(plan)
    (out / "results.json").write_text(json.dumps({"split": "sealed:" + commit, "complete": False}))
    assert look.main(["--plan", plan, "--out", str(out), "--test-log", str(log)]) == 2
    assert "has no line for it" in capsys.readouterr().err
    # Started with other parameters than the run holds now: it does not continue.
    log.write_text(json.dumps({"sealed_plan_commit": commit, "commit": look.provenance.commit()["commit"],
                               "params_sha256": {"pqn:x": "0" * 64}}) + "\n")
    assert look.main(["--plan", plan, "--out", str(out), "--test-log", str(log)]) == 2
    assert "a look continues only on what it started with" in capsys.readouterr().err


def test_a_plan_with_an_empty_list_or_another_margin_is_refused(finished_pqn_run, tmp_path):
    path = _plan(str(tmp_path), finished_pqn_run)
    with open(path) as f:
        plan = json.load(f)
    for field, value, message in (("planners", [], "must not be empty"), ("rule", {"margin": 0.05}, "rule.margin")):
        with open(path, "w") as f:
            json.dump({**plan, field: value}, f)
        with pytest.raises(ValueError, match=message):
            look.read_plan(path)


def test_a_policy_plays_at_the_levels_its_entry_names_and_no_others(finished_pqn_run, tmp_path):
    path = _plan(str(tmp_path), finished_pqn_run)
    with open(path) as f:
        plan = json.load(f)
    # A level the plan does not hold is refused, naming the entry.
    with open(path, "w") as f:
        json.dump({**plan, "policies": [{**plan["policies"][0], "levels": ["high"]}]}, f)
    with pytest.raises(ValueError, match=r"policies\[0\].levels must be a non-empty subset"):
        look.read_plan(path)
    for levels in ("none", ["none", "none"], []):  # a string, a level twice, none at all
        with open(path, "w") as f:
            json.dump({**plan, "policies": [{**plan["policies"][0], "levels": levels}]}, f)
        with pytest.raises(ValueError, match=r"policies\[0\].levels must be"):
            look.read_plan(path)
    with open(path, "w") as f:
        json.dump({**plan, "policies": plan["policies"] * 2}, f)
    with pytest.raises(ValueError, match="a policy is named twice"):
        look.read_plan(path)
    with open(path, "w") as f:
        json.dump({**plan, "policies": [{**plan["policies"][0], "levels": ["none"]}]}, f)
    _git(str(tmp_path), "commit", "-qam", "the member at none only")
    out, log = str(tmp_path / "look"), str(tmp_path / "log.jsonl")
    results = look.look(path, out, log)
    member = next(label for label in results["results"]["none"] if label != "velocity_obstacle")
    assert set(results["results"]["medium"]) == {"velocity_obstacle"}  # the planner at every level
    assert set(results["verdicts"]["none"]) == {member} and results["verdicts"]["medium"] == {}


def test_the_committed_plan_names_members_that_exist_and_play_their_average():
    """studies/final_look/plan.json as committed: every entry a member of a kept run whose averaged parameters
    are there, each run once per member, every member of each run named."""
    from jaxplan.agents.config import read_config
    from jaxplan.training import checkpoint

    root = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
    plan = look.read_plan(os.path.join(root, look.PLAN))
    runs: dict[str, list[int]] = {}
    for entry in plan["policies"]:
        runs.setdefault(entry["run"], []).append(entry["member"])
    assert len(runs) == 2
    for run, members in runs.items():
        config = read_config(os.path.join(root, run))
        assert sorted(members) == list(range(config.num_seeds)) and config.params_ema > 0
        assert checkpoint.params_steps(os.path.join(root, run, checkpoint.AVERAGE_FOLDER)) == [config.total_env_steps]
    assert plan["episodes"] == 500 and plan["rule"]["margin"] == comparison.MARGIN
