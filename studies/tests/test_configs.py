"""The sensing study's configs reproduce its committed runs: each YAML, read as `jaxplan train --config` reads it,
gives the config the run recorded (docs/runs/NAME/config.json), field for field."""

import dataclasses
import json
import pathlib

import pytest

from jaxplan.cli import train as train_cli

ROOT = pathlib.Path(__file__).resolve().parents[2]
CONFIGS = sorted((ROOT / "studies" / "sensing" / "configs").glob("*.yaml"))


def test_every_config_of_the_study_has_its_committed_run():
    assert sorted(c.stem for c in CONFIGS) == sorted(
        ["mixture-pqn-sensing", "mixture-pqn-tracks", "mixture-pqn-tracks-medium", "mixture-pqn-tracks-finetune",
         "mixture-pqn-tracks-finetune-more", "mixture-pqn-tracks-finetune-third"])


@pytest.mark.parametrize("path", CONFIGS, ids=lambda p: p.stem)
def test_the_config_gives_the_committed_runs_config(path):
    args = train_cli.build_parser().parse_args(["--config", str(path), "--num-seeds", "3",
                                                "--run-dir", f"runs/{path.stem}"])
    config = dataclasses.asdict(train_cli.config_from_args(args))
    recorded = json.loads((ROOT / "docs" / "runs" / path.stem / "config.json").read_text())
    as_json = json.loads(json.dumps(config))
    assert {k: v for k, v in as_json.items() if k in recorded} == recorded
    assert set(as_json) >= set(recorded)


def test_the_noisy_checks_kept_members_play_the_average_its_check_played():
    # keep_check keeps the Polyak average beside the last iterate: a kept check with params_ema > 0 that kept only
    # its iterate could not be played as it was checked (loading it fails in one line rather than play the iterate).
    from jaxplan.deploy import methods

    folder = ROOT / "studies" / "recipe" / "check-noisy"
    config = json.loads((folder / "config.json").read_text())
    assert config["params_ema"] > 0
    method = methods.parse_policy(str(folder), 4)
    assert method.source["average"] is True and method.source["members"] == 5
    assert method.source["env_steps"] == config["total_env_steps"]


def test_the_noisy_checks_kept_average_plays_the_episodes_its_check_recorded():
    # The kept params_ema/ is what the end-of-run check played: member 1's greedy play of circle_crossing's 200
    # validation episodes from it gives the check's outcomes episode for episode, and its last iterate does not.
    from jaxplan.deploy import run_policy
    from jaxplan.evaluation import rollouts, splits
    from jaxplan.training import validation

    folder = ROOT / "studies" / "recipe" / "check-noisy"
    recorded = json.loads((folder / "eval.json").read_text())["seed_1"]["circle_crossing"]["outcomes"]
    outcomes = {}
    for average in (True, False):
        run = run_policy.load(str(folder), 1, average=average)
        env, env_params = validation.evaluation_scenarios(run.trainer)["circle_crossing"]
        stats = validation.greedy_rollout(run.trainer, env, env_params, 200)(
            run.params, splits.scenario_key("validation", "circle_crossing"))
        outcomes[average] = rollouts.summarise(stats, dt=float(env_params.dt))["outcomes"]
    assert outcomes[True] == recorded and outcomes[False] != recorded
