"""The trainer split over devices and processes: the same numbers as on one device, arrays really
split, checkpoints that move between device counts, two processes that train as one.

Forced host devices must be set before JAX starts, so each check runs in a subprocess
(`tests/distributed_checks.py`, or the CLI).
"""

import json
import os
import shutil
import socket
import subprocess
import sys

import numpy as np
import pytest

from jaxplan.world.registry import MIXTURE

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
CHECKS = os.path.join(ROOT, "tests", "distributed_checks.py")


def _env(devices: int | None = None, **extra: str) -> dict:
    env = {**os.environ, "JAX_PLATFORMS": "cpu", **extra}
    if devices:
        env["XLA_FLAGS"] = f"{env.get('XLA_FLAGS', '')} --xla_force_host_platform_device_count={devices}".strip()
    return env


def _run(args: list[str], env: dict, timeout: int = 300) -> subprocess.CompletedProcess:
    result = subprocess.run([sys.executable, *args], env=env, cwd=ROOT, capture_output=True, text=True,
                            timeout=timeout)
    assert result.returncode == 0, result.stderr[-3000:]
    return result


# One worker for the PQN 4-device checks and CLI runs: they compile the same PQN programs, which XLA's
# persistent cache (conftest) then compiles once. DQN's check shares nothing with them: another group.
@pytest.mark.parametrize("algorithm", [
    pytest.param("dqn", marks=pytest.mark.xdist_group("four_devices_dqn")),
    pytest.param("pqn", marks=pytest.mark.xdist_group("four_devices")),
])
def test_four_devices_compute_what_one_does_with_arrays_really_split(algorithm):
    r = json.loads(_run([CHECKS, "equal", algorithm], _env(4)).stdout.strip().splitlines()[-1])[algorithm]
    # The same draws, batches and envs: observations and episode tallies are bit-equal. The
    # gradients' sums run in another order over 4 blocks, so parameters differ at float32
    # rounding (~1e-7 of their size per step, SGD so nothing magnifies it); a wrong split
    # (a batch drawn per device, a gradient summed instead of averaged) moves them by > 1e-3.
    assert r["obs_equal"] and r["episodes_equal"]
    assert r["param_diff"] <= 1e-6 * max(1.0, r["param_scale"]), r["param_diff"]
    for one, four in zip(r["loss_one"], r["loss_four"]):
        np.testing.assert_allclose(four, one, rtol=1e-5, atol=1e-8)
    assert r["updates"] > 0
    # Envs split one per device, parameters on every device.
    assert r["obs_spec"] == "P(None, 'data')" and r["obs_devices"] == 4
    assert r["obs_shard_shapes"] == [[1, 1, 80, 80, 3]] and r["params_replicated"]


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def test_two_processes_on_localhost_train_as_one(tmp_path):
    port = _free_port()
    env = _env(None, JAXPLAN_CHECK_DIR=str(tmp_path))
    workers = [subprocess.Popen([sys.executable, CHECKS, "process", str(port), str(i)], env=env, cwd=ROOT,
                                stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True) for i in range(2)]
    outs = []
    for worker in workers:
        stdout, stderr = worker.communicate(timeout=300)
        assert worker.returncode == 0, stderr[-3000:]
        outs.append(json.loads(stdout.strip().splitlines()[-1]))
    assert [o["devices"] for o in outs] == [2, 2] and [o["local_devices"] for o in outs] == [1, 1]
    assert all(o["obs_devices"] == 2 for o in outs)  # the envs span both processes
    assert outs[0]["digest"] == outs[1]["digest"] and outs[0]["losses"] == outs[1]["losses"]
    assert os.path.isfile(tmp_path / "checkpoints" / "48" / "commit_success.txt")  # orbax, both processes


TINY = ["--algorithm", "pqn", "--num-envs", "4", "--rollout-steps", "4", "--num-minibatches", "2",
        "--total-env-steps", "48", "--log-every", "16", "--checkpoint-every", "16", "--optimizer", "sgd",
        "--learning-rate", "0.05", "--conv-features", "8,8,8", "--hidden", "32", "--eval-episodes", "4"]


def _metrics(run_dir) -> list[dict]:
    with open(os.path.join(run_dir, "metrics.jsonl")) as f:
        return [json.loads(line) for line in f]


@pytest.fixture(scope="module")
def four_device_run(tmp_path_factory):
    four = str(tmp_path_factory.mktemp("distributed") / "four")
    err = _run(["-m", "jaxplan.train", *TINY, "--devices", "4", "--run-dir", four], _env(4)).stderr
    assert "(4 device(s), 1 process(es))" in err
    return four


@pytest.mark.xdist_group("four_devices")
@pytest.mark.parametrize("devices", [1, 2])
def test_cli_on_four_devices_resumes_on_fewer(four_device_run, tmp_path, devices):
    four = four_device_run
    resumed = str(tmp_path / "resumed")
    shutil.copytree(four, resumed)
    shutil.rmtree(os.path.join(resumed, "checkpoints", "48"))
    err = _run(["-m", "jaxplan.train", "--resume", resumed, "--devices", str(devices)], _env(4)).stderr
    assert "resuming" in err and f"({devices} device(s), 1 process(es))" in err
    before, after = _metrics(four), _metrics(resumed)
    assert [r["env_steps"] for r in after] == [16, 32, 48]
    for a, b in zip(before, after):
        assert a["episodes"] == b["episodes"] and a["updates"] == b["updates"]
        np.testing.assert_allclose(b["loss"], a["loss"], rtol=1e-5)  # rounding only: 4 blocks summed, then fewer
    with open(os.path.join(four, "eval.json")) as f, open(os.path.join(resumed, "eval.json")) as g:
        assert json.load(f)["seed_0"]["crossing"] == json.load(g)["seed_0"]["crossing"]


@pytest.mark.xdist_group("four_devices_mixture")  # shares no program with the crossing runs: a worker of its own
def test_the_mixture_recipe_trains_on_four_devices(tmp_path):
    # The mixture draws a scenario per episode; every component is drawn and one selected, so shard_map sees one
    # program whatever the components fix or draw. The recipe's own flags, cut to a few rollouts.
    run = str(tmp_path / "mixture")
    tiny = ["--num-envs", "8", "--rollout-steps", "4", "--num-minibatches", "2", "--total-env-steps", "64",
            "--log-every", "32", "--checkpoint-every", "64", "--conv-features", "8,8,8", "--hidden", "32",
            "--eval-episodes", "0"]
    err = _run(["-m", "jaxplan.train", "--preset", "mixture-pqn", *tiny, "--devices", "4", "--run-dir", run],
               _env(4)).stderr
    assert "(4 device(s), 1 process(es))" in err
    rows = _metrics(run)
    assert [r["env_steps"] for r in rows] == [32, 64] and rows[-1]["updates"] > 0
    assert all(np.isfinite(r["loss"]) for r in rows)
    # Each component's curve is logged, its episodes summed over the four blocks like the row's.
    for row in rows:
        assert sum(row[f"episodes/{name}"] for name in MIXTURE) == row["episodes"]


BAD_DEVICE_FLAGS = [
    (["--devices", "4", "--algorithm", "pqn", "--num-envs", "6", "--rollout-steps", "4", "--num-minibatches", "2",
      "--log-every", "24", "--checkpoint-every", "24", "--total-env-steps", "48"],
     "TrainConfig.num_envs must be a multiple of the device count (4)"),
    (["--devices", "4", "--batch-size", "6"], "TrainConfig.batch_size must give batches of a multiple"),
    (["--devices", "5"], "--devices must be in [1, 4]"),
    (["--coordinator", "127.0.0.1:1234"], "go together"),
]

# Every refusal in one process with 4 forced devices (one start of JAX, not five): the CLI's main per
# flag set, its exit code and what it wrote to stderr.
_REFUSE_ALL = """
import contextlib, io, json, sys
from jaxplan.cli import train as train_cli
results = []
for flags in json.loads(sys.argv[1]):
    err = io.StringIO()
    with contextlib.redirect_stderr(err):
        try:
            code = train_cli.main(flags)
        except SystemExit as exit:
            code = exit.code
    results.append([code, err.getvalue()])
print(json.dumps(results))
"""


@pytest.fixture(scope="module")
def refusals():
    flags = json.dumps([f for f, _ in BAD_DEVICE_FLAGS])
    return json.loads(_run(["-c", _REFUSE_ALL, flags], _env(4)).stdout.strip().splitlines()[-1])


@pytest.mark.parametrize("case", range(len(BAD_DEVICE_FLAGS)))
def test_bad_device_flags_are_one_line_exit_2(refusals, case):
    code, stderr = refusals[case]
    lines = stderr.strip().splitlines()
    message = BAD_DEVICE_FLAGS[case][1]
    assert code == 2 and len(lines) == 1 and message in lines[0], stderr[-2000:]

