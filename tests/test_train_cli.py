"""`python -m jaxplan.train` end to end: metrics, checkpoints, exact resume, clear errors."""

import dataclasses
import json
import os
import shutil
import subprocess
import sys
import time

import jax
import numpy as np
import pytest
from conftest import TINY_RUN

from jaxplan.agents import make_train, seed_keys
from jaxplan.agents.config import read_config
from jaxplan.cli import sweep as sweep_cli
from jaxplan.cli import train as train_cli
from jaxplan.deploy import methods
from jaxplan.deploy import run_policy as policy
from jaxplan.evaluation import splits, suite
from jaxplan.training import checkpoint, distributed, fine_tune, metrics, run_folder

# The tests sharing the tiny finished run (conftest.finished_run) go to one xdist worker, which builds it once.
pytestmark = pytest.mark.xdist_group("finished_run")


def test_run_writes_metrics_checkpoints_and_evaluation(finished_run, capsys):
    with open(os.path.join(finished_run, "metrics.jsonl")) as f:
        rows = [json.loads(line) for line in f]
    assert [r["env_steps"] for r in rows] == [32, 64, 96]
    assert rows[-1]["updates"] > 0 and np.isfinite(rows[-1]["loss"])
    assert set(metrics.METRIC_FIELDS) <= set(rows[0])
    with open(os.path.join(finished_run, "metrics.csv")) as f:
        assert f.readline().strip().split(",") == list(metrics.METRIC_FIELDS)
        assert len(f.readlines()) == 3
    assert checkpoint.latest_step(os.path.join(finished_run, "checkpoints")) == 96
    with open(os.path.join(finished_run, "eval.json")) as f:
        record = json.load(f)
    assert record["split"] == "validation" and record["seed"] == splits.VALIDATION_SEED
    assert record["provenance"]["machine"]["cores"] >= 1 and record["train_wall_s"] > 0
    result = record["seed_0"]["crossing"]  # the env trained on, on its validation episodes
    assert result["episodes"] == 8
    assert np.isclose(result["success_rate"] + result["collision_rate"] + result["timeout_rate"], 1.0)
    with open(os.path.join(finished_run, "config.json")) as f:
        assert json.load(f)["num_envs"] == 4


def _resume_and_compare(finished_run, tmp_path, last: int, previous: int, chunk: int) -> None:
    """A copy of the finished run that "died" after its second-last checkpoint, resumed, equals it."""
    import jax

    resumed = str(tmp_path / "resumed")
    shutil.copytree(finished_run, resumed)
    shutil.rmtree(os.path.join(resumed, "checkpoints", str(last)))
    assert checkpoint.latest_step(os.path.join(resumed, "checkpoints")) == previous
    assert train_cli.main(["--resume", resumed]) == 0
    config = read_config(finished_run)
    trainer = make_train(config)
    like = jax.jit(jax.vmap(trainer.init))(jax.random.split(jax.random.key(0), 1))
    original, _ = checkpoint.restore(os.path.join(finished_run, "checkpoints"), last, like)
    again, meta = checkpoint.restore(os.path.join(resumed, "checkpoints"), last, like)
    assert meta["iteration"] == last // config.num_envs
    for a, b in zip(jax.tree.leaves(original), jax.tree.leaves(again)):
        np.testing.assert_array_equal(a, b)
    with open(os.path.join(resumed, "metrics.jsonl")) as f:
        assert [json.loads(line)["env_steps"] for line in f] == list(range(chunk, last + 1, chunk))


def _tensorboard_scalars(folder: str) -> dict[str, list[tuple[int, float]]]:
    """Every scalar in a folder's event files, read as TFRecords of Event protos."""
    import struct

    from tensorboardX.proto import event_pb2

    scalars: dict[str, list[tuple[int, float]]] = {}
    for name in sorted(os.listdir(folder)):
        with open(os.path.join(folder, name), "rb") as f:
            data = f.read()
        offset = 0
        while offset < len(data):
            (length,) = struct.unpack("<Q", data[offset:offset + 8])
            event = event_pb2.Event.FromString(data[offset + 12:offset + 12 + length])
            offset += 12 + length + 4
            for value in event.summary.value:
                scalars.setdefault(value.tag, []).append((event.step, value.simple_value))
    return scalars


def test_tensorboard_gets_the_metrics_rows(finished_run):
    with open(os.path.join(finished_run, "metrics.jsonl")) as f:
        rows = [json.loads(line) for line in f]
    scalars = _tensorboard_scalars(os.path.join(finished_run, "tensorboard"))
    assert [step for step, _ in scalars["seed_0/loss"]] == [r["env_steps"] for r in rows] == [32, 64, 96]
    np.testing.assert_allclose([v for _, v in scalars["seed_0/loss"]], [r["loss"] for r in rows], rtol=1e-6)
    assert "seed_0/env_steps" not in scalars and "seed_0/episode_return" in scalars


@pytest.mark.xdist_group("wandb")
def test_wandb_gets_the_metrics_rows_offline(tmp_path, monkeypatch):
    from jaxplan.training import loggers

    monkeypatch.setenv("WANDB_MODE", "offline")  # never the network
    (writer,) = loggers.make_writers(loggers.parse_kinds("wandb"), str(tmp_path), {"num_envs": 4})
    writer.write([{"env_steps": 32, "seed": 0, "loss": 0.5, "mean_q": None, "success_rate": 0.25}])
    writer.close()
    (offline,) = [d for d in os.listdir(tmp_path / "wandb") if d.startswith("offline-run-")]
    (record,) = [f for f in os.listdir(tmp_path / "wandb" / offline) if f.endswith(".wandb")]
    # W&B's service process writes the record; once (a CI run of 2026-12-17) finish() returned while the file
    # still held only its header, so the rows get a while to land before the test judges them.
    deadline = time.monotonic() + 30
    while b"seed_0/loss" not in (data := (tmp_path / "wandb" / offline / record).read_bytes()):
        if time.monotonic() > deadline:
            break
        time.sleep(0.5)
    assert b"seed_0/loss" in data and b"seed_0/success_rate" in data and b"seed_0/mean_q" not in data


def test_resume_continues_bit_identically(finished_run, tmp_path):
    _resume_and_compare(finished_run, tmp_path, last=96, previous=64, chunk=32)


def test_a_checkpoint_from_before_the_mixture_component_resumes_exactly(finished_run, tmp_path):
    # The second-last checkpoint rewritten as it was saved before EnvState had `component`: without that leaf in
    # the envs' states and in the replay's final states. The run resumes from it and learns exactly as before.
    import jax
    from flax import serialization

    resumed = str(tmp_path / "old")
    shutil.copytree(finished_run, resumed)
    folder = os.path.join(resumed, "checkpoints")
    shutil.rmtree(os.path.join(folder, "96"))
    config = read_config(finished_run)
    like = jax.jit(jax.vmap(make_train(config).init))(jax.random.split(jax.random.key(0), 1))
    state, meta = checkpoint.restore(folder, 64, like)

    def without_component(tree):
        return {k: without_component(v) for k, v in tree.items() if k != "component"} if isinstance(tree, dict) \
            else tree

    old = without_component(serialization.to_state_dict(state))
    assert "component" not in old["env_state"] and "component" not in old["replay"]["items"]["final_state"]
    shutil.rmtree(os.path.join(folder, "64"))
    os.remove(os.path.join(folder, "64.sha256"))
    checkpoint.save(folder, 64, old, meta)
    assert train_cli.main(["--resume", resumed]) == 0
    original, _ = checkpoint.restore(os.path.join(finished_run, "checkpoints"), 96, like)
    again, _ = checkpoint.restore(folder, 96, like)
    flat = lambda tree: jax.tree_util.tree_flatten_with_path(tree)[0]  # noqa: E731
    for (path, a), (_, b) in zip(flat(original), flat(again)):
        if checkpoint.path_name(path).rsplit("/", 1)[-1] != "component":  # -1 for the episodes under way then
            np.testing.assert_array_equal(jax.random.key_data(a) if jax.dtypes.issubdtype(a.dtype, jax.dtypes.prng_key)
                                          else a, jax.random.key_data(b) if jax.dtypes.issubdtype(
                                              b.dtype, jax.dtypes.prng_key) else b)


@pytest.mark.xdist_group("finished_pqn_run")
def test_pqn_trains_evaluates_and_resumes_through_the_same_cli(finished_pqn_run, tmp_path):
    with open(os.path.join(finished_pqn_run, "metrics.jsonl")) as f:
        rows = [json.loads(line) for line in f]
    # 4 envs x 4 steps a rollout, one rollout a chunk, 2 epochs x 2 minibatches each.
    assert [r["updates"] for r in rows] == [4, 8, 12] and all(np.isfinite(r["loss"]) for r in rows)
    with open(os.path.join(finished_pqn_run, "eval.json")) as f:
        assert json.load(f)["seed_0"]["crossing"]["episodes"] == 8
    _resume_and_compare(finished_pqn_run, tmp_path, last=48, previous=32, chunk=16)


@pytest.mark.xdist_group("finished_pqn_run")
def test_evaluation_draws_the_image_the_run_was_trained_on(finished_pqn_run, monkeypatch):
    # TINY_PQN_RUN sets its own pixel size and time cost: jaxplan.evaluate plays the policy on the image it
    # learned from, in the scenario's own task (its rewards), so every figure but the return equals the run's
    # own end-of-run check on the same validation episodes.

    method = methods.learned_method(finished_pqn_run)
    assert method.sensor == (("pixel_size", 0.12), ("sensing_tracker", 1))
    assert method.source["sensor"] == {"pixel_size": 0.12, "sensing_tracker": 1} and suite.reads_tracks(method)
    played = []
    rollout_fn = suite._rollout_fn
    monkeypatch.setattr(suite, "_rollout_fn", lambda method, env, params, episodes: played.append(params) or
                        rollout_fn(method, env, params, episodes))
    mine = suite.evaluate_scenario(method, "crossing", 8, "validation", speed=False)
    assert [(float(p.pixel_size), float(p.time_weight)) for p in played] == [(pytest.approx(0.12), pytest.approx(0.1))]
    with open(os.path.join(finished_pqn_run, "eval.json")) as f:
        own = json.load(f)["seed_0"]["crossing"]
    assert set(mine) == set(own) and mine["mean_return"] != own["mean_return"]
    assert {k: v for k, v in mine.items() if k != "mean_return"} == {k: v for k, v in own.items()
                                                                    if k != "mean_return"}


@pytest.mark.xdist_group("finished_pqn_run")
def test_a_run_trained_on_its_worlds_tracks_reads_them_in_the_noise_study_and_no_second_tracker(finished_pqn_run,
                                                                                                 tmp_path, capsys):
    from studies.sensing import noise_study, tune_learned_tracker

    out = tmp_path / "study"
    assert noise_study.main(["--policy", finished_pqn_run, "--policy", "potential_field", "--tracks", "--levels",
                             "none,medium", "--scenarios", "crossing", "--episodes", "4", "--out", str(out)]) == 0
    results = json.loads((out / "results.json").read_text())["results"]
    for level in ("none", "medium"):  # one column for the run, the tracks it was trained on at every level
        assert {label: entry["reads"] for label, entry in results[level].items()} == {
            "pqn:" + os.path.basename(finished_pqn_run): "80x80x3 image of the tracks",
            "potential_field": "true state" if level == "none" else "tracked detections"}
    capsys.readouterr()
    assert tune_learned_tracker.main(["--policy", finished_pqn_run, "--episodes", "4"]) == 2
    assert "trained on its world's own tracks (sensing_tracker 1)" in capsys.readouterr().err


@pytest.mark.xdist_group("finished_pqn_run")
def test_a_fine_tune_starts_from_the_runs_parameters_member_for_member(finished_pqn_run, tmp_path, capsys):
    from conftest import TINY_PQN_RUN

    from jaxplan.deploy import run_policy as policy

    start = [read_config(finished_pqn_run)]  # the same network; a fresh optimiser, a fresh start
    trainer = make_train(start[0])
    state = distributed.sharded_init(trainer, distributed.make_mesh(), np.asarray(
        jax.random.key_data(seed_keys(start[0]))))
    started = fine_tune.start_from(trainer, state, finished_pqn_run)
    loaded = policy.load(finished_pqn_run, policy.ENSEMBLE)
    for new, saved, fresh in zip(*(jax.tree.leaves(t) for t in (started.params, loaded.params, state.params))):
        np.testing.assert_array_equal(new, saved)
        assert not np.array_equal(new, fresh)  # trained parameters, not the init
    for name in ("ema_params",):  # the average starts at the loaded parameters too
        for new, saved in zip(jax.tree.leaves(getattr(started, name)), jax.tree.leaves(loaded.params)):
            np.testing.assert_array_equal(new, saved)
    for new, fresh in zip(jax.tree.leaves(started.opt_state), jax.tree.leaves(state.opt_state)):
        np.testing.assert_array_equal(new, fresh)  # zero moments and count: the optimiser starts over
    out = str(tmp_path / "tuned")
    assert train_cli.main(TINY_PQN_RUN + ["--init-params", finished_pqn_run, "--num-seeds", "2", "--run-dir", out]) == 2
    assert f"init_params: {finished_pqn_run} has 1 member(s), this run trains 2" in capsys.readouterr().err


@pytest.mark.xdist_group("finished_pqn_run")
def test_a_run_that_keeps_an_average_saves_and_plays_it(finished_pqn_run):
    import jax

    from jaxplan.deploy import run_policy as policy

    assert checkpoint.params_steps(os.path.join(finished_pqn_run, "params_ema")) == [16, 32, 48]
    trainer = make_train(read_config(finished_pqn_run))
    like = jax.jit(jax.vmap(trainer.init))(jax.random.split(jax.random.key(0), 1))
    _, state, _ = checkpoint.restore_latest(os.path.join(finished_pqn_run, "checkpoints"), like)
    played, last_iterate = policy.load(finished_pqn_run), policy.load(finished_pqn_run, average=False)
    for name, loaded, saved in (("average", played, state.ema_params), ("last iterate", last_iterate, state.params)):
        for a, b in zip(jax.tree.leaves(loaded.params), jax.tree.leaves(saved)):
            np.testing.assert_array_equal(a, b[0], err_msg=name)
    assert any(not np.array_equal(a, b) for a, b in zip(jax.tree.leaves(played.params),
                                                        jax.tree.leaves(last_iterate.params)))


@pytest.mark.xdist_group("finished_pqn_run")
def test_the_greedy_curve_of_a_run_with_an_average_ends_at_its_own_check(finished_pqn_run, tmp_path):
    from studies.ablations import greedy_curve

    out = str(tmp_path / "curve.json")
    assert greedy_curve.main([finished_pqn_run, "--episodes", "8", "--out", out]) == 0
    with open(out) as f:
        curve = json.load(f)["runs"][finished_pqn_run]
    with open(os.path.join(finished_pqn_run, "eval.json")) as f:
        own_check = json.load(f)["seed_0"]["crossing"]["success_rate"]
    # The run judged the average it plays (policy.load's test above tells the two parameter sets apart).
    assert curve["played"] == "average" and curve["steps"] == [16, 32, 48]
    assert curve["seed_0"]["crossing"][-1] == own_check


@pytest.mark.parametrize("flags, field", [
    (["--batch-size", "128", "--buffer-size", "64"], "batch_size"),
    (["--num-envs", "0"], "num_envs"),
    (["--learning-rate", "-0.1"], "learning_rate"),
    (["--env", "nowhere"], "env"),
    (["--env", "gymnax:Nowhere-v0"], "Nowhere-v0"),
    (["--env-param", "bogus=1"], "bogus"),
    (["--env-param", "num_obstacles=99"], "num_obstacles"),
    (["--config", "/nonexistent/config.json"], "--config"),
    (["--buffer-size", "1000000000"], "buffer_size is too large"),  # hundreds of GiB: refused before allocating
    (["--run-dir", "/proc/version"], "is a file"),
    (["--run-dir", "/proc/jaxplan-run"], "/proc/jaxplan-run"),  # unwritable
    (["--total-env-steps", "100000000000000000000", "--log-every", "16", "--num-envs", "16"], "total_env_steps"),
    (["--seed", "100000000000000000000000"], "seed"),
    (["--learning-rate", "inf"], "learning_rate"),
    (["--learning-starts", "300000"], "learning_starts"),
])
def test_bad_config_is_one_line_exit_2(flags, field, capsys):
    code = train_cli.main(flags)
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2
    assert len(err) == 1 and err[0].startswith("error:") and field in err[0] and "Traceback" not in err[0]


@pytest.mark.parametrize("text, message", [
    ('{"num_envs": "4"}', "num_envs must be of type int"),
    ('{"no_such_field": 1}', "unknown TrainConfig field(s) ['no_such_field']"),
    ("[1, 2]", "expected a mapping"),
    ("{not json", "--config"),
])
def test_bad_config_file_is_one_line_exit_2(text, message, tmp_path, capsys):
    path = tmp_path / "config.json"
    path.write_text(text)
    assert train_cli.main(["--config", str(path)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and message in err[0]


def test_config_file_then_flags_and_env_params(finished_run, tmp_path):
    parse = train_cli.build_parser().parse_args
    again = train_cli.config_from_args(parse(["--config", os.path.join(finished_run, "config.json")]))
    assert again == dataclasses.replace(read_config(finished_run), run_dir="")  # a new run gets a new folder
    (tmp_path / "c.yaml").write_text("num_envs: 8\nconv_features: [4, 4, 4]\nhidden: 16\n")
    config = train_cli.config_from_args(parse(["--config", str(tmp_path / "c.yaml"), "--hidden", "8",
                                           "--env-param", "num_obstacles=3", "--env-param", "goal=8,8.5"]))
    assert (config.num_envs, config.conv_features, config.hidden) == (8, (4, 4, 4), 8)
    assert config.env_overrides == (("num_obstacles", 3), ("goal", (8, 8.5)))
    params = make_train(config).env_params
    assert params.num_obstacles == 3 and params.goal == (8, 8.5)


@pytest.mark.xdist_group("cartpole_run")  # its own run: free to go to either worker
def test_a_gymnax_env_trains_by_name_and_is_judged_by_greedy_returns(tmp_path):
    run_dir = str(tmp_path / "cartpole")
    with jax.numpy_dtype_promotion("standard"):  # gymnax's CartPole mixes Python floats and int32 actions
        code = train_cli.main(["--env", "gymnax:CartPole-v1", "--mlp-features", "8", "--num-envs", "4",
                           "--total-env-steps", "64", "--log-every", "32", "--checkpoint-every", "32",
                           "--learning-starts", "16", "--buffer-size", "64", "--batch-size", "8",
                           "--eval-episodes", "6", "--run-dir", run_dir])
    assert code == 0
    with open(os.path.join(run_dir, "eval.json")) as f:
        summary = json.load(f)["seed_0"]["gymnax:CartPole-v1"]
    assert summary["episodes"] == 6 and 1 <= summary["mean_length"] <= 500
    assert summary["mean_return"] == pytest.approx(summary["mean_length"])  # CartPole pays 1 a step
    assert summary["return_ci95"][0] <= summary["mean_return"] <= summary["return_ci95"][1]


def test_a_run_folder_holds_one_run(finished_run, tmp_path, capsys):
    with open(os.path.join(finished_run, "metrics.jsonl")) as f:
        before = f.read()
    assert train_cli.main(["--run-dir", finished_run, "--total-env-steps", "20000"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "not empty" in err[0] and "--resume" in err[0] and "--overwrite" in err[0]
    with open(os.path.join(finished_run, "metrics.jsonl")) as f:
        assert f.read() == before  # nothing of the old run was touched
    copy = str(tmp_path / "copy")
    shutil.copytree(finished_run, copy)
    run_folder.check_new_run_dir(copy, overwrite=True)
    assert set(os.listdir(copy)) <= {".lock"}  # --overwrite: the old run is gone before the new one starts
    (tmp_path / "notes").mkdir()
    (tmp_path / "notes" / "mine.txt").write_text("not a run")
    with pytest.raises(ValueError, match="holds no run"):
        run_folder.check_new_run_dir(str(tmp_path / "notes"), overwrite=True)
    assert (tmp_path / "notes" / "mine.txt").exists()
    with pytest.raises(ValueError, match="is a file"):
        run_folder.check_new_run_dir(str(tmp_path / "notes" / "mine.txt"), overwrite=False)


@pytest.mark.parametrize("flags, message", [
    (["--learning-rate", "0.1"], "--learning-rate 0.1 (the run has 0.0005)"),
    (["--preset", "pqn"], "--preset"),
    (["--env-param", "num_obstacles=2"], "--env-param"),
])
def test_resume_refuses_flags_that_would_change_the_run(finished_run, flags, message, capsys):
    assert train_cli.main(["--resume", finished_run, *flags]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and message in err[0]


@pytest.mark.parametrize("damage, message", [
    ("metrics", "metrics.jsonl"),
    ("config", "config.json"),
    ("checkpoints", "no intact checkpoint"),
])
def test_a_damaged_run_folder_on_resume_is_one_line(finished_run, tmp_path, damage, message, capsys):
    run_dir = str(tmp_path / "run")
    shutil.copytree(finished_run, run_dir)
    if damage == "metrics":
        with open(os.path.join(run_dir, "metrics.jsonl"), "a") as f:
            f.write("{not json\n")
    elif damage == "config":
        with open(os.path.join(run_dir, "config.json"), "w") as f:
            f.write('{"num_envs": 4, "no_such_field": 1}')
    else:
        for step in checkpoint.params_steps(os.path.join(run_dir, "params")):
            shutil.rmtree(os.path.join(run_dir, "checkpoints", str(step)), ignore_errors=True)
            os.makedirs(os.path.join(run_dir, "checkpoints", str(step)))
    code = train_cli.main(["--resume", run_dir])
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2 and err[-1].startswith("error:") and message in err[-1], err


@pytest.mark.xdist_group("diverged_run")  # its own run: free to go to another worker than finished_run's
def test_divergence_stops_the_run_and_keeps_the_last_good_checkpoint(tmp_path, capsys):
    run_dir = str(tmp_path / "diverged")
    # No update in the first chunk (learning starts at 32), plain SGD at 1e6 without clipping in the second.
    flags = [*TINY_RUN, "--learning-starts", "32", "--optimizer", "sgd", "--learning-rate", "1e6",
             "--max-grad-norm", "0", "--run-dir", run_dir]
    assert train_cli.main(flags) == 3
    err = capsys.readouterr().err.strip().splitlines()[-1]
    assert "diverged in the chunk ending at env step 64" in err and f"{run_dir}/checkpoints/32" in err
    assert checkpoint.latest_step(os.path.join(run_dir, "checkpoints")) == 32
    assert checkpoint.params_steps(os.path.join(run_dir, "params")) == [32]
    assert not os.path.exists(os.path.join(run_dir, "eval.json"))
    with open(os.path.join(run_dir, "metrics.jsonl")) as f:
        rows = [json.loads(line) for line in f]
    assert rows[0]["loss"] is None  # no update yet: null, not NaN
    assert rows[1]["env_steps"] == 64 and not np.isfinite(rows[1]["loss"])  # what diverged: NaN
    assert np.all(np.isfinite(jax.tree.leaves(policy.load(run_dir).params)[0]))  # the kept one is good
    # A non-finite save is refused by evaluation and export alike.
    raw, meta = checkpoint.load_params(os.path.join(run_dir, "params"), 32)
    poisoned = jax.tree.map(lambda x: np.full_like(x, np.nan), raw)
    checkpoint.save_params(os.path.join(run_dir, "params"), 96, poisoned, {**meta, "env_steps": 96})
    with pytest.raises(ValueError, match="non-finite parameters"):
        policy.load(run_dir, at_step=96)


def test_bad_flag_value_from_the_shell():
    result = subprocess.run([sys.executable, "-m", "jaxplan.train", "--num-envs", "many"], capture_output=True,
                            text=True)
    assert result.returncode == 2
    assert result.stderr.strip().startswith("error:") and "num-envs" in result.stderr
    assert "Traceback" not in result.stderr and len(result.stderr.strip().splitlines()) == 1


def test_help_lists_every_field_with_its_meaning(capsys):
    with pytest.raises(SystemExit):
        train_cli.main(["--help"])
    out = capsys.readouterr().out
    for flag, meaning in (("--buffer-size", "replay capacity"), ("--double-dqn", "online net picks"),
                          ("--preset", "starting values"), ("--env-param", "EnvParams field"),
                          ("--config", "JSON file"), ("--mlp-features", "MLP's layer widths")):
        assert flag in out and meaning in out


def test_progress_beats_while_the_first_chunk_compiles_and_stops_at_the_first_update(capsys):
    import time

    from jaxplan.training.progress import Progress

    progress = Progress(1000, every_s=0.05)
    progress.wait_for_first_chunk()
    time.sleep(0.3)
    progress.update(100, {"steps_per_s": 100.0, "epsilon": 0.9, "loss": 0.1, "mean_q": 1.0,
                          "episode_return": -6.0, "success_rate": 0.0})
    time.sleep(0.2)
    lines = capsys.readouterr().err.strip().splitlines()
    assert len(lines) >= 3 and all("0/1000 | compiling and running the first chunk" in line for line in lines[:-1])
    assert "100/1000" in lines[-1]  # nothing after the first update


def test_progress_line_says_when_no_update_has_run_yet(capsys):
    from jaxplan.training.progress import Progress

    row = {"steps_per_s": 100.0, "epsilon": 0.9, "loss": None, "mean_q": None,
           "episode_return": -6.0, "success_rate": 0.0}
    progress = Progress(1000)
    progress.update(100, row)
    progress.update(200, {**row, "loss": 0.25, "mean_q": 1.5})
    first, second = capsys.readouterr().err.strip().splitlines()
    assert "nan" not in first and "filling replay" in first
    assert "loss 0.2500 | Q 1.50" in second and "ETA 0.1 min" in second  # 800 steps at 100 a second
    # Three seeds share the rate: each seed's 800 remaining steps take three times as long.
    Progress(1000, seeds=3).update(200, {**row, "loss": 0.25, "mean_q": 1.5})
    assert "ETA 0.4 min" in capsys.readouterr().err


@pytest.mark.xdist_group("finished_pqn_run")
def test_a_sweep_of_the_average_rate_keeps_an_average_for_every_member():
    from jaxplan.agents.config import TrainConfig
    from jaxplan.agents.presets import PRESETS
    from jaxplan.training import sweep

    plain = TrainConfig(**PRESETS["pqn"])
    assert sweep.keep_average_if_swept(plain, [("params_ema", [0.0, 0.99])]).params_ema == 0.99
    assert sweep.keep_average_if_swept(plain, [("params_ema", [0.0])]) == plain
    assert sweep.keep_average_if_swept(plain, [("gamma", [0.9])]) == plain


@pytest.mark.xdist_group("finished_pqn_run")
def test_sweep_trains_a_grid_in_one_program_and_ranks_it_on_validation(tmp_path, capsys):
    from conftest import TINY_PQN_RUN


    out = str(tmp_path / "sweep")
    assert sweep_cli.main(TINY_PQN_RUN + ["--total-env-steps", "16", "--eval-episodes", "4", "--run-dir", out,
                                      "--set", "learning_rate=1e-4,1e-2", "--set", "gamma=0.9",
                                      "--set", "env.goal_reward=7"]) == 0
    with open(os.path.join(out, "summary.json")) as f:
        summary = json.load(f)
    assert summary["split"] == "validation" and len(summary["rows"]) == 2
    assert {r["label"] for r in summary["rows"]} == {"learning_rate=0.0001,gamma=0.9,env.goal_reward=7",
                                                     "learning_rate=0.01,gamma=0.9,env.goal_reward=7"}
    for row in summary["rows"]:
        folder = os.path.join(out, "settings", row["label"])
        with open(os.path.join(folder, "config.json")) as f:
            config = json.load(f)
        assert config["learning_rate"] == row["setting"]["learning_rate"] and config["gamma"] == 0.9
        with open(os.path.join(folder, "env_params.json")) as f:
            assert json.load(f) == {"goal_reward": 7}
        with open(os.path.join(folder, "eval.json")) as f:
            assert json.load(f)["seed_0"]["crossing"]["episodes"] == 4
    with open(os.path.join(out, "metrics.jsonl")) as f:
        assert sorted({json.loads(line)["seed"] for line in f}) == [0, 1]  # one member per setting
    # The sweep's folder stacks every member's parameters: each loads as a policy, one past them is refused.
    from jaxplan.deploy import run_policy as policy

    assert policy.load(out, seed_index=1).members == 2
    with pytest.raises(ValueError, match=r"seed index must be in \[0, 2\)"):
        policy.load(out, seed_index=2)
    with open(os.path.join(out, "summary.md")) as f:
        assert "| setting | crossing | mean |" in f.read()


@pytest.mark.parametrize("flags, message", [
    (["--set", "batch_size=8,16"], "NAME one of"),  # not a traced knob
    (["--set", "gamma=0.9,2"], "TrainConfig.gamma must be in (0, 1]"),
    (["--set", "env.image_size=40"], "traced EnvParams field"),  # static: it sets the image's shape
    (["--set", "env.robot_speed=-1"], "EnvParams.robot_speed must be >= 0"),
    ([], "at least one knob"),
])
def test_bad_sweep_is_one_line_exit_2(flags, message, capsys):

    assert sweep_cli.main(flags) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and message in err[0]
