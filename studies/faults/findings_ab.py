"""Issue 32's nine findings as one file that runs on 4bb3db5 and on the commit that fixed them (import names differ).

Not part of the suite (its name is no test's): copy it into tests/ of a checkout of either commit and run it there,
as studies/faults/README.md says. It fails on 4bb3db5 and passes after the fixes; both outputs are kept beside it.
"""
import os
import shutil
import signal
import subprocess
import sys

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from conftest import TINY_RUN

import jaxplan

try:
    from jaxplan.cli import train as train_cli
    from jaxplan.deploy import run_policy as policy
    from jaxplan.training import checkpoint
    from jaxplan.training import memory as MEMORY
except ImportError:  # 4bb3db5
    from jaxplan import checkpoint, policy
    from jaxplan import train as train_cli
    MEMORY = train_cli
from jaxplan.agents import make_train

pytestmark = pytest.mark.xdist_group("finished_run")


def _state(run_dir, step):
    try:
        from jaxplan.agents.config import read_config as rc
    except ImportError:  # 4bb3db5
        from jaxplan.config import read_config as rc
    trainer = make_train(rc(run_dir))
    like = jax.jit(jax.vmap(trainer.init))(jax.random.split(jax.random.key(0), 1))
    return checkpoint.restore(os.path.join(run_dir, "checkpoints"), step, like)[0]


def _same(a, b):
    return all(np.array_equal(jax.random.key_data(x) if jax.dtypes.issubdtype(x.dtype, jax.dtypes.prng_key) else x,
                              jax.random.key_data(y) if jax.dtypes.issubdtype(y.dtype, jax.dtypes.prng_key) else y)
               for x, y in zip(jax.tree.leaves(a), jax.tree.leaves(b)))


def _flip(step_dir):  # inside the arrays' data (ocdbt's d/ files), not the metadata
    target = max((os.path.join(r, n) for r, _, ns in os.walk(step_dir) for n in ns
                  if os.path.basename(r) == "d"), key=os.path.getsize)
    with open(target, "r+b") as f:
        f.seek(os.path.getsize(target) // 2)
        f.write(b"\xff" * 16)


def test_f1_a_missing_newest_params_file_is_refused_not_replaced_by_an_older_one(finished_run, tmp_path):
    run_dir = str(tmp_path / "run")
    shutil.copytree(finished_run, run_dir)
    os.remove(os.path.join(run_dir, "params", "96.msgpack"))
    with pytest.raises(ValueError, match="96.msgpack is missing"):
        policy.load(run_dir)


def test_f2_a_fallback_resume_finishes(finished_run, tmp_path):
    run_dir = str(tmp_path / "run")
    shutil.copytree(finished_run, run_dir)
    _flip(os.path.join(run_dir, "checkpoints", "96"))
    import warnings
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # the fallback's warning
        assert train_cli.main(["--resume", run_dir]) == 0
    assert _same(_state(run_dir, 96), _state(finished_run, 96))


def test_f3_two_runs_into_one_folder_one_is_refused(tmp_path):
    run_dir = str(tmp_path / "run")
    runs = [subprocess.Popen([sys.executable, "-m", "jaxplan.train", *TINY_RUN, "--seed", str(s), "--run-dir", run_dir],
                             stderr=subprocess.PIPE, text=True) for s in (0, 1)]
    outs = [(p.wait(timeout=300), p.stderr.read()) for p in runs]
    for p in runs:
        p.stderr.close()
    refused = [err for code, err in outs if code == 2 and "is being written by another run" in err]
    assert len(refused) == 1, [(c, e[-300:]) for c, e in outs]


def test_f4_a_step_without_its_digest_is_not_restored(finished_run, tmp_path):
    run_dir = str(tmp_path / "run")
    shutil.copytree(finished_run, run_dir)
    _flip(os.path.join(run_dir, "checkpoints", "96"))
    os.remove(os.path.join(run_dir, "checkpoints", "96.sha256"))
    assert train_cli.main(["--resume", run_dir]) == 0
    assert _same(_state(run_dir, 96), _state(finished_run, 96))


def test_f5_a_full_disk_is_one_line_exit_2(tmp_path, capfd):
    disk = str(tmp_path / "disk")
    os.makedirs(disk)
    subprocess.run(["mount", "-t", "tmpfs", "-o", "size=600k", "tmpfs", disk], check=True)
    try:
        done = subprocess.run([sys.executable, "-m", "jaxplan.train", *TINY_RUN, "--run-dir", disk + "/run"],
                              capture_output=True, text=True, timeout=300)
        assert done.returncode == 2 and "Traceback" not in done.stderr, (done.returncode, done.stderr[-1500:])
        assert done.stderr.strip().splitlines()[-1].startswith("error: could not write ")
    finally:
        subprocess.run(["umount", disk], check=True)


def test_f6_sigterm_stops_with_a_checkpoint_and_143(tmp_path):
    run_dir = str(tmp_path / "run")
    run = subprocess.Popen([sys.executable, "-m", "jaxplan.train", *TINY_RUN, "--total-env-steps", "640",
                            "--checkpoint-every", "320", "--run-dir", run_dir], stderr=subprocess.PIPE, text=True)
    for line in run.stderr:
        if line.startswith("[#"):
            break
    run.send_signal(signal.SIGTERM)
    err = run.stderr.read()
    run.stderr.close()
    assert run.wait(timeout=60) == 143, err[-500:]
    assert err.strip().splitlines()[-1].startswith("stopped by SIGTERM")


@pytest.mark.parametrize("case", ["dt", "keep_params", "yaml", "gravity"])
def test_f7_bad_input_is_refused_naming_the_field(case, tmp_path):
    if case == "dt":
        with pytest.raises(ValueError, match="EnvParams.dt"):
            jaxplan.make("crossing", dt="abc")
    elif case == "keep_params":
        with pytest.raises(ValueError, match="keep_params"):
            args = train_cli.build_parser().parse_args(["--keep-params", "99999999999999999999999"])
            train_cli.config_from_args(args)
    elif case == "yaml":
        path = tmp_path / "twice.yaml"
        path.write_text("gamma: 0.9\ngamma: 0.99\n")
        with pytest.raises(ValueError, match="more than once"):
            train_cli.config_from_args(train_cli.build_parser().parse_args(["--config", str(path)]))
    else:
        with pytest.raises(ValueError, match="gravity"):
            jaxplan.make("gymnax:CartPole-v1", gravity=float("nan"))


def test_f8_a_chunk_too_large_for_memory_is_refused(tmp_path, monkeypatch):
    try:
        from jaxplan.agents.config import TrainConfig
    except ImportError:  # 4bb3db5
        from jaxplan.config import TrainConfig
    config = TrainConfig(num_envs=4, total_env_steps=96, log_every=32, checkpoint_every=32, learning_starts=16,
                         buffer_size=64, batch_size=8, conv_features=(4, 4, 4), hidden=8)
    trainer = make_train(config)
    state = sum(x.size * x.dtype.itemsize for x in jax.tree.leaves(jax.eval_shape(
        jax.vmap(trainer.init), jax.random.split(jax.random.key(0), 1)))
        if not jax.dtypes.issubdtype(x.dtype, jax.dtypes.prng_key))
    monkeypatch.setattr(MEMORY, "available_memory", lambda device: 2 * state)
    assert train_cli.main([*TINY_RUN, "--run-dir", str(tmp_path / "run")]) == 2


@pytest.mark.parametrize("case", ["action", "state", "far"])
def test_f9_wrong_shapes_are_value_errors_and_a_far_robot_is_flagged(case):
    env, params = jaxplan.make("crossing")
    state = env.reset(jax.random.key(0), params)[1]
    if case == "action":
        with pytest.raises(ValueError, match="shape"):
            env.step(jax.random.key(1), state, jnp.array([1, 2]), params)
    elif case == "state":
        trap, trap_params = jaxplan.make("trap")
        with pytest.raises(ValueError, match="obstacle_pos"):
            env.step(jax.random.key(1), trap.reset(jax.random.key(0), trap_params)[1], 0, params)
    else:
        far = state.replace(robot_pos=jnp.array([1e30, 1e30], jnp.float32))
        _, _, reward, _, _, info = env.step(jax.random.key(1), far, 0, params)
        assert np.isfinite(float(reward)) and bool(info["state_error"])
