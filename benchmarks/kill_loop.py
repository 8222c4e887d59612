"""kill -9 at random moments: a tiny run killed again and again, resumed after each kill, equals an uninterrupted one.

Trains a tiny DQN run once to fill a compilation cache, then once more without interruption, noting when its first
progress line came (its start-up: imports, compile, restore); then trains the same config in a second folder,
sending each process SIGKILL at a moment drawn uniformly from its start to 3 s past that start-up (so kills land in
start-up, restore, chunks and checkpoint writes alike), and resuming with `--resume` after each kill, `--kills`
times (default 20); then lets it finish. The two folders must then agree exactly: every params file (arrays and
metadata, wall times aside), every metrics row (timings aside), the validation results in eval.json, the final
checkpoint's TrainState, and the set of files (a checkpoint step's folder counted as one: orbax names its data
files at random); and `jaxplan evaluate`'s loader must play the newest step. Writes
benchmarks/results/kill_loop.json (each kill's moment, the steps complete after it, the verdicts); exit 1 when
anything differs.

    python benchmarks/kill_loop.py [--kills 20] [--seed 0] [--out benchmarks/results/kill_loop.json]
"""

from __future__ import annotations

import argparse
import json
import os
import random
import subprocess
import sys
import tempfile
import time

import numpy as np

sys.path.insert(0, os.path.dirname(__file__))
from timing import write_record  # noqa: E402

FLAGS = ["--num-envs", "4", "--total-env-steps", "1920", "--log-every", "32", "--checkpoint-every", "64",
         "--learning-starts", "16", "--buffer-size", "64", "--batch-size", "8", "--conv-features", "4,4,4",
         "--hidden", "8", "--eval-episodes", "8", "--keep-params", "0"]
TIMING = ("wall_s", "steps_per_s")
WINDOW_S = 3.0  # past the start-up: the seconds of training a kill may land in


def _train(args: list[str], env: dict) -> subprocess.Popen:
    return subprocess.Popen([sys.executable, "-m", "jaxplan.train", *args], stdout=subprocess.DEVNULL,
                            stderr=subprocess.PIPE, text=True, env=env)


def _complete(run_dir: str) -> list[int]:
    from jaxplan.training import checkpoint

    return checkpoint.complete_steps(os.path.join(run_dir, "checkpoints"))


def _files(run_dir: str) -> list[str]:
    """The run folder's files, each checkpoint step's folder as one entry (orbax names its data files at random)."""
    found = []
    for root, folders, names in os.walk(run_dir):
        if os.path.basename(root) == "checkpoints":
            found += [os.path.join("checkpoints", f) + "/" for f in folders]
            folders.clear()
        found += [os.path.relpath(os.path.join(root, n), run_dir) for n in names if n != ".lock"]
    return sorted(found)


def _same_final_state(run_dir: str, reference: str, step: int) -> bool:
    import jax

    from jaxplan.agents import make_train
    from jaxplan.agents.config import read_config
    from jaxplan.training import checkpoint

    trainer = make_train(read_config(reference))
    like = jax.jit(jax.vmap(trainer.init))(jax.random.split(jax.random.key(0), 1))
    a, _ = checkpoint.restore(os.path.join(run_dir, "checkpoints"), step, like)
    b, _ = checkpoint.restore(os.path.join(reference, "checkpoints"), step, like)
    return all(np.array_equal(jax.random.key_data(x) if jax.dtypes.issubdtype(x.dtype, jax.dtypes.prng_key) else x,
                              jax.random.key_data(y) if jax.dtypes.issubdtype(y.dtype, jax.dtypes.prng_key) else y)
               for x, y in zip(jax.tree.leaves(a), jax.tree.leaves(b)))


def _compare(run_dir: str, reference: str) -> dict:
    """Which parts of `run_dir` equal `reference`'s."""
    from jaxplan.deploy import run_policy
    from jaxplan.training import checkpoint

    def rows(folder):
        with open(os.path.join(folder, "metrics.jsonl")) as f:
            return [{k: v for k, v in json.loads(line).items() if k not in TIMING} for line in f]

    def params(folder, step):
        raw, meta = checkpoint.load_params(os.path.join(folder, "params"), step)
        return raw, {k: v for k, v in meta.items() if k != "wall_s"}

    steps = checkpoint.params_steps(os.path.join(run_dir, "params"))
    same_params = steps == checkpoint.params_steps(os.path.join(reference, "params"))
    for step in steps if same_params else []:
        (a, meta_a), (b, meta_b) = params(run_dir, step), params(reference, step)
        import jax

        same_params &= meta_a == meta_b and all(np.array_equal(x, y) for x, y in
                                                zip(jax.tree.leaves(a), jax.tree.leaves(b)))
    with open(os.path.join(run_dir, "eval.json")) as f, open(os.path.join(reference, "eval.json")) as g:
        same_eval = json.load(f)["seed_0"] == json.load(g)["seed_0"]
    newest = run_policy.load(run_dir).step
    extra = sorted(set(_files(run_dir)) ^ set(_files(reference)))
    return {"params_files": same_params, "params_steps": steps, "metrics_rows": rows(run_dir) == rows(reference),
            "eval_json": same_eval, "final_state": _same_final_state(run_dir, reference, max(steps)),
            "files": not extra, "files_in_one_only": extra,
            "evaluation_plays_step": newest, "evaluation_plays_newest": newest == max(steps)}


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--kills", type=int, default=20)
    parser.add_argument("--seed", type=int, default=0, help="draws the kill moments")
    parser.add_argument("--out", default=os.path.join(os.path.dirname(__file__), "results", "kill_loop.json"))
    args = parser.parse_args()
    draw = random.Random(args.seed)
    with tempfile.TemporaryDirectory() as scratch:
        # Every process shares one compilation cache, so a restart costs its start-up, not a compile.
        env = {**os.environ, "JAX_COMPILATION_CACHE_DIR": os.path.join(scratch, "xla-cache")}
        reference = os.path.join(scratch, "reference")
        warm = _train([*FLAGS, "--run-dir", os.path.join(scratch, "warm")], env)
        warm.communicate()
        started = time.perf_counter()
        whole = _train([*FLAGS, "--run-dir", reference], env)
        startup = None
        for line in whole.stderr:
            if startup is None and line.startswith("[#"):
                startup = time.perf_counter() - started
        whole.wait()
        duration = time.perf_counter() - started
        if whole.returncode:
            sys.stderr.write(f"error: the uninterrupted run failed (exit {whole.returncode})\n")
            return 1
        run_dir = os.path.join(scratch, "killed")
        kills = []
        for number in range(args.kills):
            moment = draw.uniform(0.0, startup + WINDOW_S)
            process = _train(["--resume", run_dir] if number else [*FLAGS, "--run-dir", run_dir], env)
            try:
                process.wait(timeout=moment)
            except subprocess.TimeoutExpired:
                process.kill()
                process.wait()
            process.stderr.close()
            kills.append({"after_s": round(moment, 2), "killed": process.returncode == -9,
                          "exit": process.returncode, "complete_steps_after": _complete(run_dir)})
            if process.returncode == 0:  # it finished before the moment came: the rest would kill nothing
                break
        final = _train(["--resume", run_dir], env)
        _, err = final.communicate()
        if final.returncode:
            sys.stderr.write(f"error: the last resume failed (exit {final.returncode}): {err.strip()[-500:]}\n")
            return 1
        verdicts = _compare(run_dir, reference)
    identical = all(v for k, v in verdicts.items() if isinstance(v, bool))

    def render(record: dict) -> str:
        killed = sum(k["killed"] for k in record["kills"])
        return (f"kill -9 at {killed} random moments of a tiny run, `--resume` after each: params files, metrics, "
                f"eval.json and files {'identical to' if record['identical'] else 'DIFFERENT from'} an uninterrupted "
                f"run; evaluation plays step {record['verdicts']['evaluation_plays_step']}")

    write_record(args.out, f"python benchmarks/kill_loop.py --kills {args.kills} --seed {args.seed}", False, 1, render,
                 flags=FLAGS, uninterrupted_s=round(duration, 1), startup_s=round(startup, 1),
                 window_s=WINDOW_S, kills=kills, verdicts=verdicts, identical=identical)
    return 0 if identical else 1


if __name__ == "__main__":
    sys.exit(main())
