"""Environment steps per second, rendering included: the JAX world against batched NumPy.

Run: `make bench-env` (or `python benchmarks/env_throughput.py --quick`). Prints a table
and writes JSON. Compile time is reported apart from run time; every figure in one
table comes from the same run on the same machine.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time

import jax
import jax.numpy as jnp
import numpy as np

sys.path.insert(0, os.path.dirname(__file__))
from numpy_world import NumpyWorld  # noqa: E402

import jaxplan  # noqa: E402


def _best_of(fn, repeats: int) -> float:
    times = []
    for _ in range(repeats):
        start = time.perf_counter()
        fn()
        times.append(time.perf_counter() - start)
    return min(times)


def write_bandwidth(megabytes: int = 512) -> float:
    """Bytes per second for filling a large uint8 buffer: the ceiling for writing observations."""
    buffer = np.empty(megabytes << 20, np.uint8)
    buffer.fill(0)  # fault the pages in first
    return buffer.nbytes / _best_of(lambda: buffer.fill(1), 5)


def jax_steps(env, params, num_envs: int, steps: int, repeats: int) -> dict:
    """Env steps/s of `steps` vmapped env.step calls in one scan; observations land in the carry."""

    def run(key, states, obs):
        def body(carry, key):
            states, _ = carry
            key_act, key_step = jax.random.split(key)
            actions = jax.random.randint(key_act, (num_envs,), 0, params.num_actions)
            obs, states, *_ = jax.vmap(env.step, in_axes=(0, 0, 0, None))(
                jax.random.split(key_step, num_envs), states, actions, params)
            return (states, obs), None

        return jax.lax.scan(body, (states, obs), jax.random.split(key, steps))[0]

    obs, states = jax.vmap(env.reset, in_axes=(0, None))(jax.random.split(jax.random.key(0), num_envs), params)
    start = time.perf_counter()
    compiled = jax.jit(run).lower(jax.random.key(1), states, obs).compile()
    compile_s = time.perf_counter() - start
    jax.block_until_ready(compiled(jax.random.key(1), states, obs))
    seconds = _best_of(lambda: jax.block_until_ready(compiled(jax.random.key(2), states, obs)), repeats)
    return {"steps_per_s": num_envs * steps / seconds, "compile_s": compile_s}


def jax_render(env, params, num_envs: int, repeats: int) -> float:
    """Observations/s of the vmapped sensor alone."""
    _, states = jax.vmap(env.reset, in_axes=(0, None))(jax.random.split(jax.random.key(0), num_envs), params)
    reps = max(1, 20480 // num_envs)

    def run(states):
        def body(carry, shift):
            moved = states.replace(robot_pos=states.robot_pos + shift)
            return jax.vmap(env.observe, in_axes=(0, None))(moved, params), None

        first = jax.vmap(env.observe, in_axes=(0, None))(states, params)
        return jax.lax.scan(body, first, jnp.linspace(0.0, 0.5, reps))[0]

    compiled = jax.jit(run).lower(states).compile()
    jax.block_until_ready(compiled(states))
    return num_envs * reps / _best_of(lambda: jax.block_until_ready(compiled(states)), repeats)


def numpy_steps(env, params, num_envs: int, steps: int, repeats: int) -> tuple[float, float]:
    """Env steps/s and observations/s (render alone) of the NumPy world."""
    states = jax.vmap(env.reset_env, in_axes=(0, None))(jax.random.split(jax.random.key(0), num_envs), params)
    rng = np.random.default_rng(0)
    actions = rng.integers(0, params.num_actions, (steps, num_envs))

    def run():
        world = NumpyWorld(states, params)
        for t in range(steps):
            world.step(actions[t])

    step_s = _best_of(run, repeats)
    world = NumpyWorld(states, params)
    render_s = _best_of(lambda: [world.render() for _ in range(steps)], repeats)
    return num_envs * steps / step_s, num_envs * steps / render_s


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--envs", type=int, nargs="+", default=[1, 64, 1024, 4096])
    parser.add_argument("--obstacles", type=int, nargs="+", default=[1, 8])
    parser.add_argument("--quick", action="store_true", help="fewer steps and repeats (a smoke run)")
    parser.add_argument("--out", default="benchmarks/results/env_throughput.json")
    args = parser.parse_args()
    repeats = 1 if args.quick else 3
    bandwidth = write_bandwidth()
    rows = []
    for obstacles in args.obstacles:
        env, params = jaxplan.make("random", num_obstacles=obstacles, max_obstacles=obstacles)
        obs_bytes = params.image_size**2 * len(params.channels)
        for num_envs in args.envs:
            steps = max(4, min(400, 40960 // num_envs)) // (4 if args.quick else 1)
            np_steps = max(2, min(100, 8192 // num_envs)) // (2 if args.quick else 1)
            result = jax_steps(env, params, num_envs, steps, repeats)
            render = jax_render(env, params, num_envs, repeats)
            numpy_step, numpy_render = numpy_steps(env, params, num_envs, np_steps, repeats)
            row = {
                "obstacles": obstacles, "num_envs": num_envs,
                "jax_steps_per_s": result["steps_per_s"], "jax_compile_s": result["compile_s"],
                "jax_render_per_s": render, "numpy_steps_per_s": numpy_step, "numpy_render_per_s": numpy_render,
                "speedup_vs_numpy": result["steps_per_s"] / numpy_step,
                "fraction_of_write_bound": result["steps_per_s"] * obs_bytes / bandwidth,
            }
            rows.append(row)
            print(f"obstacles {obstacles} envs {num_envs:5d}: jax {row['jax_steps_per_s']:10.0f} steps/s "
                  f"(compile {row['jax_compile_s']:.1f} s, render {render:10.0f}/s), numpy {numpy_step:9.0f} steps/s, "
                  f"x{row['speedup_vs_numpy']:.1f}, {100 * row['fraction_of_write_bound']:.1f}% of write bound",
                  flush=True)
    print(f"\nwrite bandwidth {bandwidth / 1e9:.2f} GB/s; an observation is {obs_bytes} bytes; "
          f"devices {jax.devices()}")
    header = ("| obstacles | envs | JAX steps/s | NumPy steps/s | ratio | JAX render/s | NumPy render/s "
              "| % of write bound | compile s |")
    print("\n" + header + "\n" + "|---" * 9 + "|")
    for r in rows:
        print(f"| {r['obstacles']} | {r['num_envs']} | {r['jax_steps_per_s']:,.0f} | {r['numpy_steps_per_s']:,.0f} "
              f"| {r['speedup_vs_numpy']:.1f}x | {r['jax_render_per_s']:,.0f} | {r['numpy_render_per_s']:,.0f} "
              f"| {100 * r['fraction_of_write_bound']:.1f}% | {r['jax_compile_s']:.1f} |")
    os.makedirs(os.path.dirname(args.out) or ".", exist_ok=True)
    with open(args.out, "w") as f:
        json.dump({"write_bandwidth_bytes_per_s": bandwidth, "observation_bytes": obs_bytes,
                   "device": str(jax.devices()[0]), "rows": rows}, f, indent=2)


if __name__ == "__main__":
    main()
