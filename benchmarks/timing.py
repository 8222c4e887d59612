"""One way to time every side of a comparison (the same repeats, the median reported) and to record it."""

from __future__ import annotations

import json
import os
import statistics
import sys
import time
from collections.abc import Callable

REPEATS = 5

# A benchmark runs as a script (`python benchmarks/NAME.py`), with this folder first on its path; the repository
# root goes there too, for `studies.report`, which renders every record's table.
ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
if ROOT not in sys.path:
    sys.path.insert(1, ROOT)


def median_seconds(fn: Callable[[], object], repeats: int = REPEATS) -> tuple[float, list[float]]:
    """Run `fn` `repeats` times; the median and every sample of its wall time in seconds."""
    samples = []
    for _ in range(repeats):
        start = time.perf_counter()
        fn()
        samples.append(time.perf_counter() - start)
    return statistics.median(samples), samples


def write_json(path: str, record: dict) -> None:
    """`record` as JSON into `path` through a temporary file, flushed and renamed over it, then read back: a
    reader sees the old record or the whole new one (no jaxplan import, so a baseline checkout can use it)."""
    os.makedirs(os.path.dirname(path) or ".", exist_ok=True)
    data = json.dumps(record, indent=1)
    with open(path + ".tmp", "w") as f:
        f.write(data)
        f.flush()
        os.fsync(f.fileno())
    os.replace(path + ".tmp", path)
    with open(path) as f:
        if f.read() != data:
            raise OSError(f"{path} does not read back as written")


def write_record(out: str, command: str, quick: bool, repeats: int, render: Callable[[dict], str], **fields) -> dict:
    """Write a benchmark's results with the machine, versions and commit to `out`; print its README table."""
    from jaxplan import provenance

    record = {"provenance": provenance.provenance(), "command": command, "quick": quick, "repeats": repeats,
              "statistic": "median", **fields}
    write_json(out, record)
    print("\n" + render(record))
    return record
