"""`make train` as a new user meets it: the quickstart preset from a cold start, timed from the outside.

Runs `python -m jaxplan.train --preset quickstart` in a fresh process (no compilation cache) and records,
in seconds from the command's start, when it says it is training, its first progress line, its first real
progress update, its first checkpoint on disk, and its end, with the greedy validation success it reports
on crossing. Writes benchmarks/results/first_run.json; the README's quickstart line is generated from it.

    python benchmarks/first_run.py [--out benchmarks/results/first_run.json]
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import threading
import time

sys.path.insert(0, os.path.dirname(__file__))
from timing import write_record  # noqa: E402

COMMAND = [sys.executable, "-m", "jaxplan.train", "--preset", "quickstart"]


def render(record: dict) -> str:
    r = record["run"]
    return (f"make train: first progress line {r['first_line_s']:.0f} s after training starts, first checkpoint at "
            f"{r['first_checkpoint_s']:.0f} s, done in {r['total_s'] / 60:.1f} min with {100 * r['success']:.1f}% "
            f"greedy success on {r['episodes']} validation episodes of crossing")


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", default=os.path.join(os.path.dirname(__file__), "results", "first_run.json"))
    args = parser.parse_args()
    with tempfile.TemporaryDirectory() as scratch:
        run_dir = os.path.join(scratch, "quickstart")
        env = {k: v for k, v in os.environ.items() if not k.startswith("JAX_COMPILATION_CACHE")}
        started = time.perf_counter()
        seen: dict[str, float] = {}
        process = subprocess.Popen([*COMMAND, "--run-dir", run_dir], stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                                   text=True, env=env)

        def watch_checkpoints() -> None:
            params = os.path.join(run_dir, "params")
            while process.poll() is None and "first_checkpoint" not in seen:
                if os.path.isdir(params) and any(n.endswith(".msgpack") for n in os.listdir(params)):
                    seen["first_checkpoint"] = time.perf_counter() - started
                time.sleep(0.2)

        watcher = threading.Thread(target=watch_checkpoints, daemon=True)
        watcher.start()
        for line in process.stderr:
            now = time.perf_counter() - started
            if line.startswith("compiling the training program"):
                seen.setdefault("training_starts", now)
            elif line.startswith("[") and "training_starts" in seen:
                seen.setdefault("first_line", now)
                if "env steps/s" in line:
                    seen.setdefault("first_update", now)
        out = process.stdout.read()
        process.wait()
        total = time.perf_counter() - started
        watcher.join(timeout=1)
        if process.returncode != 0:
            sys.stderr.write(f"error: the quickstart run failed (exit {process.returncode})\n")
            return 1
        with open(os.path.join(run_dir, "eval.json")) as f:
            check = json.load(f)["seed_0"]["crossing"]
    start = seen["training_starts"]
    run = {"training_starts_s": round(start, 1), "first_line_s": round(seen["first_line"] - start, 1),
           "first_update_s": round(seen["first_update"] - start, 1),
           "first_checkpoint_s": round(seen["first_checkpoint"] - start, 1), "total_s": round(total, 1),
           "success": check["success_rate"], "success_ci95": check["success_ci95"], "episodes": check["episodes"],
           "last_line": out.strip().splitlines()[-1]}
    timed_from = ("training_starts_s and total_s from the command's start; first_line_s, first_update_s and "
                  "first_checkpoint_s from training_starts_s")
    write_record(args.out, "python benchmarks/first_run.py", False, 1, render, run=run, preset="quickstart",
                 timed_from=timed_from)
    return 0


if __name__ == "__main__":
    sys.exit(main())
