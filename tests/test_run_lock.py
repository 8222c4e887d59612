"""One writer per run folder: a second run into a folder another process is writing gets one line naming that
process, and the lock goes when its holder dies, however it dies."""

import os
import signal
import subprocess
import sys

from jaxplan.cli import train as train_cli
from jaxplan.training import run_folder

HOLD = """
import sys, time
from jaxplan.training import run_folder
held = run_folder.hold(sys.argv[1])
print("held", flush=True)
time.sleep(120)
"""
TINY = ["--preset", "pqn", "--num-envs", "4", "--rollout-steps", "4", "--num-minibatches", "2",
        "--total-env-steps", "32", "--log-every", "16", "--checkpoint-every", "32", "--conv-features", "2,2,2",
        "--hidden", "8", "--eval-episodes", "0"]


def test_a_second_writer_is_refused_naming_the_holder_and_the_lock_dies_with_it(tmp_path, capsys):
    run_dir = str(tmp_path / "run")
    holder = subprocess.Popen([sys.executable, "-c", HOLD, run_dir], stdout=subprocess.PIPE, text=True)
    try:
        assert holder.stdout.readline().strip() == "held"
        assert train_cli.main([*TINY, "--run-dir", run_dir]) == 2
        err = capsys.readouterr().err
        assert err == (f"error: {run_dir} is being written by another run (process {holder.pid}, which holds "
                       f"{run_dir}/.lock); wait for it to end, or give another --run-dir\n")
        assert os.listdir(run_dir) == [".lock"]  # the refused run wrote nothing
    finally:
        holder.send_signal(signal.SIGKILL)
        holder.wait(timeout=30)
        holder.stdout.close()
    held = run_folder.hold(run_dir)  # kill -9 released it
    held.release()


def test_a_folder_with_only_its_lock_is_new_and_overwrite_keeps_the_lock(tmp_path):
    run_dir = tmp_path / "run"
    held = run_folder.hold(str(run_dir))
    run_folder.check_new_run_dir(str(run_dir), overwrite=False)  # the lock alone: still a new folder
    (run_dir / "config.json").write_text("{}")
    (run_dir / "checkpoints").mkdir()
    try:
        run_folder.check_new_run_dir(str(run_dir), overwrite=False)
        raise AssertionError("a run's folder was taken as new")
    except ValueError as error:
        assert "is not empty: continue it with --resume" in str(error)
    run_folder.check_new_run_dir(str(run_dir), overwrite=True, remove=False)
    assert sorted(os.listdir(run_dir)) == [".lock", "checkpoints", "config.json"]  # a check alone deletes nothing
    run_folder.check_new_run_dir(str(run_dir), overwrite=True)
    assert os.listdir(run_dir) == [".lock"]
    held.release()
