"""Environment steps per second, rendering included: the JAX world against batched NumPy.

Run: `make bench-env` (or `python benchmarks/env_throughput.py --quick`). Writes
benchmarks/results/env_throughput.json (with the machine, versions and commit) and prints
the README's table. Both worlds are timed the same way: `REPEATS` timed runs of the same
number of steps after a warm-up, the median reported. Each is also timed with its sensor
switched off, so the sensor's share of a step is the difference of two like measurements.
Compile time is reported apart.
"""

from __future__ import annotations

import argparse
import dataclasses
import os
import sys
import time

import jax
import jax.numpy as jnp
import numpy as np

sys.path.insert(0, os.path.dirname(__file__))
from numpy_world import NumpyWorld  # noqa: E402
from timing import REPEATS, median_seconds, write_record  # noqa: E402

import jaxplan  # noqa: E402


def write_bandwidth(megabytes: int = 512) -> float:
    """Bytes per second for filling a large uint8 buffer: the ceiling for writing observations."""
    buffer = np.empty(megabytes << 20, np.uint8)
    buffer.fill(0)  # fault the pages in first
    return buffer.nbytes / median_seconds(lambda: buffer.fill(1))[0]


def _no_sensor(state, params):
    """A one-byte stand-in, so the step's other work stays and the image is never drawn."""
    return jnp.zeros((1,), jnp.uint8) + state.time.astype(jnp.uint8)


def jax_steps(env, params, num_envs: int, steps: int, repeats: int, vmapped: bool = False) -> dict:
    """Env steps/s of `steps` batched steps in one scan (`env.step_batch`, or with `vmapped` the unbatched
    `env.step` under vmap, as a gymnax user writes it); observations land in the carry."""
    step = jax.vmap(env.step, in_axes=(0, 0, 0, None)) if vmapped else env.step_batch

    def run(key, states, obs):
        def body(carry, key):
            states, _ = carry
            key_act, key_step = jax.random.split(key)
            actions = jax.random.randint(key_act, (num_envs,), 0, params.num_actions)
            obs, states, *_ = step(jax.random.split(key_step, num_envs), states, actions, params)
            return (states, obs), None

        return jax.lax.scan(body, (states, obs), jax.random.split(key, steps))[0]

    obs, states = jax.vmap(env.reset, in_axes=(0, None))(jax.random.split(jax.random.key(0), num_envs), params)
    start = time.perf_counter()
    compiled = jax.jit(run).lower(jax.random.key(1), states, obs).compile()
    compile_s = time.perf_counter() - start
    jax.block_until_ready(compiled(jax.random.key(1), states, obs))
    seconds, _ = median_seconds(lambda: jax.block_until_ready(compiled(jax.random.key(2), states, obs)), repeats)
    return {"steps_per_s": num_envs * steps / seconds, "compile_s": compile_s}


def numpy_steps(env, params, num_envs: int, steps: int, repeats: int, render: bool) -> float:
    """Env steps/s of the NumPy world, the same warm-up and repeats as the JAX side."""
    states = jax.vmap(env.reset_env, in_axes=(0, None))(jax.random.split(jax.random.key(0), num_envs), params)
    actions = np.random.default_rng(0).integers(0, params.num_actions, (steps, num_envs))

    def run():
        world = NumpyWorld(states, params)
        for t in range(steps):
            world.step(actions[t], render=render)

    run()
    return num_envs * steps / median_seconds(run, repeats)[0]


def measure(obstacles: int, num_envs: int, quick: bool, repeats: int) -> dict:
    env, params = jaxplan.make("random", num_obstacles=obstacles, max_obstacles=obstacles)
    blind = dataclasses.replace(env, sensor=_no_sensor)
    steps = max(4, min(400, 40960 // num_envs)) // (4 if quick else 1)
    np_steps = max(2, min(100, 8192 // num_envs)) // (2 if quick else 1)
    full = jax_steps(env, params, num_envs, steps, repeats)
    row = {
        "obstacles": obstacles, "num_envs": num_envs, "jax_steps": steps, "numpy_steps": np_steps,
        "jax_steps_per_s": full["steps_per_s"], "jax_compile_s": full["compile_s"],
        "jax_no_sensor_steps_per_s": jax_steps(blind, params, num_envs, steps, repeats)["steps_per_s"],
        "jax_vmap_step_steps_per_s": jax_steps(env, params, num_envs, steps, repeats, vmapped=True)["steps_per_s"],
        "numpy_steps_per_s": numpy_steps(env, params, num_envs, np_steps, repeats, render=True),
        "numpy_no_sensor_steps_per_s": numpy_steps(env, params, num_envs, np_steps, repeats, render=False),
    }
    row["speedup_vs_numpy"] = row["jax_steps_per_s"] / row["numpy_steps_per_s"]
    for side in ("jax", "numpy"):
        row[f"{side}_sensor_share"] = 1 - row[f"{side}_steps_per_s"] / row[f"{side}_no_sensor_steps_per_s"]
    return row


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--envs", type=int, nargs="+", default=[1, 64, 1024, 4096])
    parser.add_argument("--obstacles", type=int, nargs="+", default=[1, 8])
    parser.add_argument("--quick", action="store_true", help="fewer steps and repeats (a smoke run)")
    parser.add_argument("--out", default="benchmarks/results/env_throughput.json")
    args = parser.parse_args()
    repeats = 2 if args.quick else REPEATS
    bandwidth = write_bandwidth()
    _, params = jaxplan.make("random")
    obs_bytes = params.image_size**2 * len(params.channels)
    rows = []
    for obstacles in args.obstacles:
        for num_envs in args.envs:
            row = measure(obstacles, num_envs, args.quick, repeats)
            row["fraction_of_write_bound"] = row["jax_steps_per_s"] * obs_bytes / bandwidth
            rows.append(row)
            print(f"obstacles {obstacles} envs {num_envs:5d}: jax {row['jax_steps_per_s']:10.0f} steps/s "
                  f"(compile {row['jax_compile_s']:.1f} s, sensor {100 * row['jax_sensor_share']:.0f}%), numpy "
                  f"{row['numpy_steps_per_s']:9.0f} steps/s (sensor {100 * row['numpy_sensor_share']:.0f}%), "
                  f"x{row['speedup_vs_numpy']:.1f}", flush=True)
    from studies import report

    write_record(args.out, "make bench-env", args.quick, repeats, report.env_throughput,
                 write_bandwidth_bytes_per_s=bandwidth, observation_bytes=obs_bytes, scenario="random", rows=rows)

if __name__ == "__main__":
    main()
