"""The test suite's size and time from a fresh clone, as CI runs it: `bash .ci/run`.

Run: `make bench-suite` (or `python benchmarks/suite_time.py`). Clones the committed HEAD into
a temporary folder, runs `.ci/run` there (venv, install, `make test`), and writes
benchmarks/results/test_suite.json with the count of passed tests, pytest's own time, the
whole run's time and the machine, versions and commit.
"""

from __future__ import annotations

import argparse
import json
import os
import re
import subprocess
import sys
import tempfile
import time

sys.path.insert(0, os.path.join(os.path.dirname(__file__), ".."))
from jaxplan import provenance  # noqa: E402


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", default=os.path.join(provenance.REPO, "benchmarks/results/test_suite.json"))
    parser.add_argument("--output", help="also write pytest's whole output here (with PYTEST_ADDOPTS=--durations=N "
                                         "it lists the slowest tests)")
    args = parser.parse_args()
    with tempfile.TemporaryDirectory() as folder:
        clone = os.path.join(folder, "jaxplan")
        subprocess.run(["git", "clone", "--quiet", provenance.REPO, clone], check=True)
        started = time.perf_counter()
        done = subprocess.run(["bash", ".ci/run"], cwd=clone, capture_output=True, text=True,
                              env={**os.environ, "CI": "true"})
        wall = time.perf_counter() - started
        # The clone's own venv, so the versions are the ones the suite ran with.
        ask = "import json; from jaxplan import provenance; print(json.dumps(provenance.provenance()))"
        asked = subprocess.run([os.path.join(clone, ".venv", "bin", "python"), "-c", ask], cwd=clone,
                               capture_output=True, text=True)
        record = json.loads(asked.stdout) if asked.returncode == 0 else provenance.provenance(clone)
    if args.output:
        with open(args.output, "w") as f:
            f.write(done.stdout + done.stderr)
    # pytest's summary line, the last one that names a count: run under make, a "Leaving directory" line follows it.
    lines = done.stdout.strip().splitlines()
    tail = next((line for line in reversed(lines) if re.search(r"\d+ (passed|failed)", line)), "")
    match = re.search(r"(\d+) passed.* in ([\d.]+)s", tail)
    if done.returncode or not match or "failed" in tail:
        print(done.stdout[-3000:], done.stderr[-3000:], sep="\n", file=sys.stderr)
        return 1
    result = {"provenance": record, "command": "bash .ci/run", "passed": int(match[1]),
              "seconds": float(match[2]), "wall_s_with_install": round(wall, 1), "summary": tail}
    with open(args.out, "w") as f:
        json.dump(result, f, indent=1)
    print(tail)
    return 0


if __name__ == "__main__":
    sys.exit(main())
