"""The first run a new user makes (`make train`) keeps its promise, as its committed timing record shows: a first
progress line within 30 s of training's start, a checkpoint within its first minute, done within 5 minutes on
2 CPU cores with a policy at 95% or more on crossing's validation episodes (benchmarks/first_run.py remakes it)."""

import json
import pathlib

from jaxplan.agents.presets import PRESETS

RECORD = pathlib.Path(__file__).resolve().parents[1] / "benchmarks" / "results" / "first_run.json"


def test_the_first_run_record_meets_the_quickstart_promise():
    record = json.loads(RECORD.read_text())
    run = record["run"]
    assert record["preset"] == "quickstart" and record["provenance"]["machine"]["cores"] == 2
    assert run["first_line_s"] <= 30 and run["first_checkpoint_s"] <= 60 and run["total_s"] <= 300
    assert run["success"] >= 0.95 and run["episodes"] >= 1000
    assert "jaxplan evaluate --policy" in run["last_line"] and "--video 2" in run["last_line"]


def test_make_train_runs_the_preset_the_record_timed():
    makefile = (pathlib.Path(__file__).resolve().parents[1] / "Makefile").read_text()
    assert "-m jaxplan.train --preset quickstart" in makefile
    assert PRESETS["quickstart"]["checkpoint_every"] <= PRESETS["quickstart"]["total_env_steps"] // 10
