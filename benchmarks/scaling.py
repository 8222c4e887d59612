"""Env steps/s and updates/s of the fused trainer against the number of devices it is split over.

Run: `make bench-scaling` (or `python benchmarks/scaling.py --quick`). Each learner (the DQN
default preset and the PQN preset, on crossing) runs the CLI's program
(`jaxplan.training.distributed`: the envs split over a mesh of N devices) at the same global config
for every N; a warm-up chunk, then `REPEATS` timed chunks, the median reported, compile apart.
Without an accelerator the devices are host devices forced with
`--xla_force_host_platform_device_count` (set here before JAX starts): they share this
machine's cores, so the figures show what splitting costs, not a speed-up. With accelerators
(`--real`), the real devices are used. Writes benchmarks/results/scaling.json with the
machine, versions and commit.
"""

from __future__ import annotations

import argparse
import os
import sys

DEVICE_COUNTS = (1, 2, 4)

if __name__ == "__main__" and "--real" not in sys.argv:
    os.environ["XLA_FLAGS"] = (f"{os.environ.get('XLA_FLAGS', '')} "
                               f"--xla_force_host_platform_device_count={max(DEVICE_COUNTS)}").strip()

import time  # noqa: E402

import jax  # noqa: E402
import numpy as np  # noqa: E402

sys.path.insert(0, os.path.dirname(__file__))
from timing import REPEATS, median_seconds, write_record  # noqa: E402

from jaxplan.agents.config import TrainConfig  # noqa: E402
from jaxplan.agents.presets import PRESETS  # noqa: E402
from jaxplan.training import distributed  # noqa: E402
from studies import report  # noqa: E402

# Each preset with a chunk of a few seconds; DQN learns from the first chunk on, so every timed one updates.
LEARNERS = {
    "dqn:default": ("default", dict(log_every=2_048, learning_starts=2_048, total_env_steps=204_800,
                                    checkpoint_every=204_800)),
    "pqn": ("pqn", {}),
}
QUICK = {"dqn:default": dict(log_every=512, learning_starts=512, checkpoint_every=51_200, total_env_steps=51_200),
         "pqn": dict(log_every=1_024)}


def measure(config: TrainConfig, devices: int, repeats: int) -> dict:
    mesh = distributed.make_mesh(devices)
    trainer = distributed.sharded_trainer(config, mesh)
    state = distributed.sharded_init(trainer, mesh, np.asarray(jax.random.key_data(jax.random.key(0)))[None])
    start = time.perf_counter()
    run = distributed.sharded_run(trainer, mesh, state, config.chunk_iterations, False).lower(
        state, np.int32(0), None).compile()
    compile_s = time.perf_counter() - start
    # DQN: warm up past learning_starts, so every timed chunk updates on schedule.
    first = -(-config.learning_starts // config.log_every) * config.chunk_iterations if config.algorithm == "dqn" else 0
    iteration = 0
    while iteration <= first:
        state, _ = run(state, np.int32(iteration), None)
        iteration += config.chunk_iterations
    jax.block_until_ready(state)
    updates_before = int(np.asarray(state.updates)[0])
    holder = {"state": state, "iteration": iteration}

    def chunk():
        holder["state"], _ = run(holder["state"], np.int32(holder["iteration"]), None)
        holder["iteration"] += config.chunk_iterations
        jax.block_until_ready(holder["state"])

    seconds, samples = median_seconds(chunk, repeats)
    updates = (int(np.asarray(holder["state"].updates)[0]) - updates_before) / repeats
    return {"algorithm": config.algorithm, "devices": devices, "compile_s": round(compile_s, 1),
            "env_steps_per_chunk": config.log_every, "seconds": seconds, "samples": samples,
            "env_steps_per_s": config.log_every / seconds, "updates_per_s": updates / seconds}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="small chunks, 2 repeats (a smoke run)")
    parser.add_argument("--real", action="store_true", help="the real devices, not forced host devices")
    parser.add_argument("--out", default="benchmarks/results/scaling.json")
    args = parser.parse_args()
    repeats = 2 if args.quick else REPEATS
    rows = []
    for name, (preset, overrides) in LEARNERS.items():
        config = TrainConfig(**{**PRESETS[preset], **overrides, **(QUICK[name] if args.quick else {}),
                                "eval_episodes": 0})
        for devices in DEVICE_COUNTS:
            if devices <= len(jax.devices()):
                row = {"learner": name, **measure(config, devices, repeats)}
                print(f"{name} on {devices} device(s): {row['env_steps_per_s']:.0f} env steps/s, "
                      f"{row['updates_per_s']:.1f} updates/s", file=sys.stderr)
                rows.append(row)
    kind = "real" if args.real else "forced host devices sharing the CPU's cores"
    write_record(args.out, "python benchmarks/scaling.py" + (" --quick" if args.quick else "")
                 + (" --real" if args.real else ""), args.quick, repeats, report.scaling, device_kind=kind,
                 platform=jax.devices()[0].platform, rows=rows)


if __name__ == "__main__":
    main()
