"""Nothing lost: a crash at any moment of a checkpoint's writing, a corrupt or unrecorded step, a full disk, a
signal and a run too large for memory each end in one line, and a resume continues exactly where it can.

The crash moments are `jaxplan.training.checkpoint.crash_point`'s: in this process a crash there is an exception
that nothing catches (what a kill leaves on disk, since nothing is written after it); one test kills a real run
with SIGKILL through $JAXPLAN_KILL_AT, and benchmarks/kill_loop.py kills one at 20 random moments.
"""

import json
import os
import shutil
import signal
import subprocess
import sys
import time

import jax
import numpy as np
import pytest
from conftest import TINY_RUN

from jaxplan.agents import make_train
from jaxplan.agents.config import TrainConfig, read_config
from jaxplan.cli import evaluate as evaluate_cli
from jaxplan.cli import export as export_cli
from jaxplan.cli import train as train_cli
from jaxplan.deploy import run_policy as policy
from jaxplan.training import checkpoint, distributed, memory

pytestmark = pytest.mark.xdist_group("finished_run")
TIMING = ("wall_s", "steps_per_s")  # what differs between two runs of the same program


class Crash(BaseException):
    """A crash at a checkpoint's crash point: raised past every handler, as a kill would stop the process."""


def crash_at(monkeypatch, point: str | None) -> None:
    def crash_point(name: str) -> None:
        if name == point:
            raise Crash(name)

    monkeypatch.setattr(checkpoint, "crash_point", crash_point)


def _rows(run_dir):
    with open(os.path.join(run_dir, "metrics.jsonl")) as f:
        return [{k: v for k, v in json.loads(line).items() if k not in TIMING} for line in f]


def _params(run_dir, step, folder="params"):
    raw, meta = checkpoint.load_params(os.path.join(run_dir, folder), step)
    return raw, {k: v for k, v in meta.items() if k != "wall_s"}


def _state(run_dir, step):
    trainer = make_train(read_config(run_dir))
    like = jax.jit(jax.vmap(trainer.init))(jax.random.split(jax.random.key(0), 1))
    return checkpoint.restore(os.path.join(run_dir, "checkpoints"), step, like)[0]


def assert_same_run(run_dir, reference, steps=(32, 64, 96)):
    """Every params file, the metrics rows and the final state equal the uninterrupted run's (timings aside)."""
    assert _rows(run_dir) == _rows(reference)
    assert checkpoint.params_steps(os.path.join(run_dir, "params")) == list(steps)
    for step in steps:
        (got, got_meta), (want, want_meta) = _params(run_dir, step), _params(reference, step)
        assert got_meta == want_meta
        jax.tree.map(np.testing.assert_array_equal, got, want)
    jax.tree.map(np.testing.assert_array_equal, _state(run_dir, steps[-1]), _state(reference, steps[-1]))
    with open(os.path.join(run_dir, "eval.json")) as f, open(os.path.join(reference, "eval.json")) as g:
        assert json.load(f)["seed_0"] == json.load(g)["seed_0"]
    assert checkpoint.incomplete_steps(os.path.join(run_dir, "checkpoints")) == []


def test_a_crash_at_every_moment_of_a_checkpoint_resumes_into_the_uninterrupted_run(finished_run, tmp_path,
                                                                                   monkeypatch, capsys):
    run_dir = str(tmp_path / "run")
    ckpt_dir = os.path.join(run_dir, "checkpoints")
    # (crash point, the step it crashes in, the newest complete step it leaves)
    moments = [("state_saved", 32, None), ("inside_params", 32, None), ("params_saved", 32, None),
               ("committed", 32, 32), ("state_saved", 64, 32), ("inside_params", 64, 32), ("params_saved", 64, 32)]
    for number, (point, step, complete) in enumerate(moments):
        crash_at(monkeypatch, point)
        with pytest.raises(Crash):
            train_cli.main(["--resume", run_dir] if number else [*TINY_RUN, "--run-dir", run_dir])
        assert checkpoint.latest_step(ckpt_dir) == complete, point
        if complete is None:  # nothing complete: evaluation refuses in one line, never plays a partial step
            with pytest.raises(ValueError, match="no complete checkpoint.*--resume"):
                policy.load(run_dir)
        else:  # the newest complete step, named, with its params file: never an older one, never a partial one
            assert policy.load(run_dir).step == complete
        assert step in checkpoint.incomplete_steps(ckpt_dir) or point == "committed"
    crash_at(monkeypatch, None)
    capsys.readouterr()
    assert train_cli.main(["--resume", run_dir]) == 0
    assert "removed the incomplete step 64" in capsys.readouterr().err
    assert_same_run(run_dir, finished_run)


def test_killed_with_sigkill_the_moment_a_steps_record_appears_its_params_are_there(tmp_path):
    """Finding 1: killed the moment checkpoints/32.sha256 appeared, the run had no params/32.msgpack."""
    run_dir = str(tmp_path / "run")
    env = {**os.environ, checkpoint.KILL_AT: "committed"}
    done = subprocess.run([sys.executable, "-m", "jaxplan.train", *TINY_RUN, "--run-dir", run_dir], env=env,
                          capture_output=True, text=True, timeout=300)
    assert done.returncode == -signal.SIGKILL, done.stderr[-2000:]
    assert checkpoint.latest_step(os.path.join(run_dir, "checkpoints")) == 32
    assert checkpoint.files_intact(os.path.join(run_dir, "checkpoints"), 32)
    assert policy.load(run_dir).step == 32


@pytest.mark.parametrize("damage", ["missing", "truncated"])
def test_a_missing_or_damaged_newest_params_file_is_refused_and_resume_writes_it_again(finished_run, tmp_path,
                                                                                         damage, capsys):
    run_dir = str(tmp_path / "run")
    shutil.copytree(finished_run, run_dir)
    path = os.path.join(run_dir, "params", "96.msgpack")
    if damage == "missing":
        os.remove(path)
    else:
        with open(path, "r+b") as f:
            f.truncate(100)
    reason = "is missing" if damage == "missing" else "does not match its digest"
    with pytest.raises(ValueError, match=f"96.msgpack {reason}.*; it belongs to step 96, the run's newest complete "
                                         f"checkpoint, which `jaxplan train --resume {run_dir}` writes it again"):
        policy.load(run_dir)  # never step 64 in its place
    capsys.readouterr()
    assert export_cli.main([run_dir, "--out", str(tmp_path / "export")]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and reason in err and "--resume" in err
    assert evaluate_cli.main(["--policy", run_dir, "--episodes", "2", "--out", str(tmp_path / "eval")]) == 2
    assert reason in capsys.readouterr().err
    assert train_cli.main(["--resume", run_dir]) == 0
    assert "the params files of step 96 were missing or damaged; written again" in capsys.readouterr().err
    assert policy.load(run_dir).step == 96
    assert_same_run(run_dir, finished_run)
    if damage == "missing":  # the evaluation names the step it plays
        assert evaluate_cli.main(["--policy", run_dir, "--scenarios", "crossing", "--episodes", "8",
                                  "--out", str(tmp_path / "eval")]) == 0
        assert f"{run_dir} at env step 96\n" in capsys.readouterr().err


def test_a_resume_after_a_corrupt_newest_step_sets_it_aside_and_finishes(finished_run, tmp_path, capsys):
    """Finding 2: a fallback resume retrained from step 64, then failed on 'Checkpoint for step 96 already exists'
    every time."""
    run_dir = str(tmp_path / "run")
    shutil.copytree(finished_run, run_dir)
    step_dir = os.path.join(run_dir, "checkpoints", "96")
    largest = max((os.path.join(r, n) for r, _, ns in os.walk(step_dir) for n in ns), key=os.path.getsize)
    with open(largest, "r+b") as f:
        f.seek(os.path.getsize(largest) // 2)
        f.write(b"\xff" * 16)
    with pytest.warns(UserWarning, match="step 96: .*does not match its digest.*set aside.*using step 64"):
        assert train_cli.main(["--resume", run_dir]) == 0
    aside = os.path.join(run_dir, "set_aside", "checkpoint-96")
    assert sorted(os.listdir(aside)) == ["96", "96.sha256", "params"]
    assert sorted(os.listdir(os.path.join(aside, "params"))) == ["96.msgpack", "96.msgpack.sha256"]
    assert_same_run(run_dir, finished_run)
    assert train_cli.main(["--resume", run_dir]) == 0  # and again: nothing left in the way


@pytest.mark.parametrize("damage", ["bytes", "manifest"])
def test_a_step_without_its_record_is_never_restored(finished_run, tmp_path, damage, capsys):
    """Finding 4: a step without a digest restored 16 flipped bytes silently. Finding 9: a truncated manifest
    without a digest gave four tracebacks."""
    run_dir = str(tmp_path / "run")
    shutil.copytree(finished_run, run_dir)
    ckpt_dir = os.path.join(run_dir, "checkpoints")
    files = [os.path.join(r, n) for r, _, ns in os.walk(os.path.join(ckpt_dir, "96")) for n in ns]
    target = (max(files, key=os.path.getsize) if damage == "bytes" else
              next(f for f in files if "manifest" in os.path.basename(f)))
    with open(target, "r+b") as f:
        if damage == "bytes":
            f.seek(os.path.getsize(target) // 2)
            f.write(b"\xff" * 16)
        else:
            f.truncate(os.path.getsize(target) // 2)
    os.remove(os.path.join(ckpt_dir, "96.sha256"))
    with pytest.raises(ValueError, match="has no digest"):
        checkpoint.verify(ckpt_dir, 96)
    assert policy.load(run_dir).step == 64  # 96 is not complete; 64 is the newest that is
    assert train_cli.main(["--resume", run_dir]) == 0
    err = capsys.readouterr().err
    assert "removed the incomplete step 96" in err and "Traceback" not in err
    assert_same_run(run_dir, finished_run)


def _mount_tmpfs(path, size):
    os.makedirs(path)
    done = subprocess.run(["mount", "-t", "tmpfs", "-o", f"size={size}", "tmpfs", path], capture_output=True)
    if done.returncode:
        pytest.skip(f"cannot mount a tmpfs here ({done.stderr.decode().strip()}): needs root")


def _on_disk(folder):
    """Bytes `folder`'s files take on a tmpfs: each rounded up to its 4 KiB pages."""
    return sum(-(-os.path.getsize(os.path.join(r, n)) // 4096) * 4096 for r, _, ns in os.walk(folder) for n in ns)


def test_a_full_disk_is_one_line_naming_the_path_and_the_free_space_and_keeps_the_last_checkpoint(finished_run,
                                                                                                   tmp_path):
    """Finding 5: a full disk gave 450 to 930 lines of tracebacks ending in 'Event loop is closed'. A real process:
    orbax's threads report late (at collection, at exit), where an in-process test would not see them."""
    disk = str(tmp_path / "disk")
    first = (_on_disk(os.path.join(finished_run, "checkpoints", "32")) +
             _on_disk(os.path.join(finished_run, "params")) // 3)
    _mount_tmpfs(disk, f"{2 * first // 1024 + 64}k")  # room for the first step or two, not for three
    try:
        run_dir = os.path.join(disk, "run")
        done = subprocess.run([sys.executable, "-m", "jaxplan.train", *TINY_RUN, "--run-dir", run_dir],
                              capture_output=True, text=True, timeout=300)
        err = [line for line in done.stderr.strip().splitlines() if not line.startswith("[")]  # progress aside
        assert done.returncode == 2, done.stderr[-3000:]
        assert err[-1].startswith(f"error: could not write {run_dir}/") and "No space left on device" in err[-1]
        assert " MB free there)" in err[-1]
        ckpt_dir = os.path.join(run_dir, "checkpoints")
        last = checkpoint.latest_step(ckpt_dir)
        assert last in (32, 64), err  # the disk filled before the run's end, after its first step
        assert err[-1].endswith(f"the last complete checkpoint is {ckpt_dir}/{last}; continue with: "
                                f"jaxplan train --resume {run_dir}")
        assert len(err) == 3, err  # the run folder, the compile, the error: nothing else
        checkpoint.verify(ckpt_dir, last)
        assert checkpoint.files_intact(ckpt_dir, last) and checkpoint.incomplete_steps(ckpt_dir) == []
        leftovers = [n for _, _, ns in os.walk(run_dir) for n in ns if n.endswith(".tmp")]
        assert leftovers == []
    finally:
        subprocess.run(["umount", disk], check=True)


@pytest.mark.parametrize("signum, code", [(signal.SIGTERM, 143), (signal.SIGINT, 130)])
def test_a_signal_stops_the_run_within_seconds_with_a_checkpoint_and_resume_finishes_it(tmp_path, signum, code):
    """Finding 6: SIGTERM lost the work since the last checkpoint; SIGINT printed a 32-line traceback."""
    run_dir = str(tmp_path / "run")
    flags = [*TINY_RUN, "--total-env-steps", "640", "--checkpoint-every", "320", "--run-dir", run_dir]
    run = subprocess.Popen([sys.executable, "-m", "jaxplan.train", *flags], stderr=subprocess.PIPE, text=True)
    try:
        for line in run.stderr:  # the first progress line: training has started
            if line.startswith("[#"):
                break
        sent = time.monotonic()
        run.send_signal(signum)
        err = run.stderr.read().strip().splitlines()
        assert run.wait(timeout=60) == code
    finally:
        run.kill()
        run.stderr.close()
    assert time.monotonic() - sent < 5
    name = signal.Signals(signum).name
    assert err[-1].startswith(f"stopped by {name} at env step ") and "Traceback" not in "\n".join(err)
    step = int(err[-1].split("at env step ")[1].split(" ")[0].replace(",", ""))
    assert err[-1].endswith(f"checkpoint {run_dir}/checkpoints/{step}; continue with: jaxplan train --resume "
                            f"{run_dir}")
    assert 0 < step < 640 and checkpoint.latest_step(os.path.join(run_dir, "checkpoints")) == step
    if signum == signal.SIGTERM:
        assert train_cli.main(["--resume", run_dir]) == 0
        assert [r["env_steps"] for r in _rows(run_dir)] == list(range(32, 641, 32))


def test_a_run_whose_first_chunk_would_not_fit_is_refused_before_its_state_exists(tmp_path, monkeypatch, capsys):
    """Finding 8: the state-only estimate passed a run whose chunk then asked for far more memory."""
    config = TrainConfig(num_envs=4, total_env_steps=96, log_every=32, checkpoint_every=32, learning_starts=16,
                         buffer_size=64, batch_size=8, conv_features=(4, 4, 4), hidden=8)
    trainer = make_train(config)
    mesh = distributed.make_mesh(1)
    state_bytes = sum(x.size * x.dtype.itemsize for x in jax.tree.leaves(
        jax.eval_shape(jax.vmap(trainer.init), jax.random.split(jax.random.key(0), 1)))
        if not jax.dtypes.issubdtype(x.dtype, jax.dtypes.prng_key))
    monkeypatch.setattr(memory, "available_memory", lambda device: 2 * state_bytes)  # the state fits, the chunk not
    memory.check_memory(trainer, config, mesh)
    run_dir = str(tmp_path / "run")
    assert train_cli.main([*TINY_RUN, "--run-dir", run_dir]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert err[-1].startswith("error: TrainConfig.num_envs is too large: a chunk of the training program needs about")
    assert "of it temporaries" in err[-1]
    assert os.listdir(run_dir) == [".lock"]  # the run never started: the same --run-dir can be given again


def test_the_memory_case_of_the_fault_campaign_is_refused_by_the_compiled_programs_own_analysis():
    """10^5 envs with a replay of 10^6: the state is 2.6 GiB, the first chunk asked for 34.7 GB; a 24 GiB host."""
    config = TrainConfig(num_envs=100_000, buffer_size=1_000_000, total_env_steps=100_000, log_every=100_000,
                         checkpoint_every=100_000)
    trainer = make_train(config)
    mesh = distributed.make_mesh(1)
    keys = np.asarray(jax.random.key_data(jax.random.split(jax.random.key(0), 1)))
    abstract = distributed.abstract_init(trainer, mesh, keys)
    state_bytes = sum(x.size * x.dtype.itemsize for x in jax.tree.leaves(abstract)
                      if not jax.dtypes.issubdtype(x.dtype, jax.dtypes.prng_key))
    compiled = distributed.sharded_run(trainer, mesh, abstract, config.chunk_iterations, False).lower(
        abstract, np.int32(0), None).compile()
    need, temp = memory.program_bytes(compiled)
    assert state_bytes < 3 * 2**30 < 20 * 2**30 < need and temp > need / 2, (state_bytes, need, temp)
    memory_24 = lambda device: 24 * 2**30  # noqa: E731
    with pytest.MonkeyPatch.context() as patch:
        patch.setattr(memory, "available_memory", memory_24)
        memory.check_memory(trainer, config, mesh)  # the state alone passes, as it did
        with pytest.raises(memory.TooLarge, match="TrainConfig.num_envs is too large"):
            memory.check_program(compiled, config, mesh)
