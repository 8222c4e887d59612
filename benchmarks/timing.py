"""One way to time every side of a comparison (the same repeats, the median reported) and to record it."""

from __future__ import annotations

import json
import os
import statistics
import time
from collections.abc import Callable

REPEATS = 5


def median_seconds(fn: Callable[[], object], repeats: int = REPEATS) -> tuple[float, list[float]]:
    """Run `fn` `repeats` times; the median and every sample of its wall time in seconds."""
    samples = []
    for _ in range(repeats):
        start = time.perf_counter()
        fn()
        samples.append(time.perf_counter() - start)
    return statistics.median(samples), samples


def write_record(out: str, command: str, quick: bool, repeats: int, render: Callable[[dict], str], **fields) -> dict:
    """Write a benchmark's results with the machine, versions and commit to `out`; print its README table."""
    from jaxplan import provenance

    record = {"provenance": provenance.provenance(), "command": command, "quick": quick, "repeats": repeats,
              "statistic": "median", **fields}
    os.makedirs(os.path.dirname(out) or ".", exist_ok=True)
    with open(out, "w") as f:
        json.dump(record, f, indent=1)
    print("\n" + render(record))
    return record
