"""What the detector costs per env step: the world with a perfect sensor against the detector off and on.

Run: `make bench-sensing` (or `python benchmarks/sensing_cost.py --quick`). Times `env.step` over a
vmapped batch in one scan, as benchmarks/env_throughput.py does, for three worlds side by side in one
run: the detector replaced by the truth (the world before jaxplan.world.sensing existed), the detector at
zero noise (the default), the detector at the `high` level, and the same with the image drawn from the
robot's own tracker (`sensing_tracker` 1; the tracker runs in every step either way). Same steps, repeats and median for
each. Writes benchmarks/results/sensing_cost.json.
"""

from __future__ import annotations

import argparse
import dataclasses
import os
import sys

sys.path.insert(0, os.path.dirname(__file__))
from env_throughput import jax_steps  # noqa: E402
from timing import REPEATS, write_record  # noqa: E402

import jaxplan  # noqa: E402
from jaxplan.world import sensing  # noqa: E402

TRUTH = sensing.Detector(reset=lambda key, state, params: state, step=lambda key, before, after, params: after)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--envs", type=int, default=1024)
    parser.add_argument("--quick", action="store_true")
    parser.add_argument("--out", default="benchmarks/results/sensing_cost.json")
    args = parser.parse_args()
    repeats = 2 if args.quick else REPEATS
    steps = 10 if args.quick else 40
    env, params = jaxplan.make("random", num_obstacles=8, max_obstacles=8, max_sensing_latency=sensing.MAX_LATENCY)
    _, high = jaxplan.make("random", num_obstacles=8, max_obstacles=8, **sensing.level_overrides("high"))
    tracked = high.replace(sensing_tracker=1.0)
    rows = []
    for world, world_env, world_params in (("truth (no detector)", dataclasses.replace(env, detector=TRUTH), params),
                                           ("detector, zero noise", env, params),
                                           ("detector, high", env, high),
                                           ("detector, high, image of the tracks", env, tracked)):
        measured = jax_steps(world_env, world_params, args.envs, steps, repeats)
        rows.append({"world": world, "num_envs": args.envs, "steps": steps, **measured})
        print(f"{world}: {measured['steps_per_s']:,.0f} env steps/s", flush=True)
    from studies import report
    write_record(args.out, "make bench-sensing", args.quick, repeats, report.sensing_cost, scenario="random",
                 obstacles=8, max_sensing_latency=sensing.MAX_LATENCY, rows=rows)


if __name__ == "__main__":
    main()
