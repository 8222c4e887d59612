"""Wall-clock time for each learner to reach a greedy success rate on crossing's validation episodes.

Run: `make bench-threshold` (or `python benchmarks/time_to_threshold.py --quick`). Each learner
(the DQN default preset, the PQN preset) trains one seed in chunks of about 4,000-5,000 env
steps (`LEARNERS`), as `python -m jaxplan.train` runs its chunks; after every chunk the greedy policy plays
`--episodes` validation episodes of `crossing` (`jaxplan.splits`), outside the timed part.
A learner's time to threshold is its training wall time, compile excluded (reported apart),
up to the first chunk whose greedy success rate reaches `--threshold`. The PyTorch baseline
(`benchmarks/torch_dqn.py`) times the loop but does not learn the task (its rewards are
simplified), so its row is an estimate, labelled as one: the DQN's env steps to threshold at
the PyTorch loop's env steps/s measured in the same run. Writes
benchmarks/results/time_to_threshold.json with the machine, versions and commit.
"""

from __future__ import annotations

import argparse
import dataclasses
import functools
import os
import sys
import time

import jax
import jax.numpy as jnp
import numpy as np

sys.path.insert(0, os.path.dirname(__file__))
from timing import REPEATS, write_record  # noqa: E402

from jaxplan import evaluation, splits  # noqa: E402
from jaxplan.agents import make_train  # noqa: E402
from jaxplan.config import PRESETS, TrainConfig  # noqa: E402

# Each learner's preset, checked about as often: every 4,000 env steps for DQN (its default logs every
# 10,000), every 5,120 (10 rollouts) for PQN. Checkpoints are not written here.
LEARNERS = {"dqn:default": ("default", dict(log_every=4_000, checkpoint_every=200_000)), "pqn": ("pqn", {})}


def time_to_threshold(config: TrainConfig, threshold: float, episodes: int, max_env_steps: int) -> dict:
    trainer = make_train(config)
    state = jax.jit(trainer.init)(jax.random.key(config.seed))
    start = time.perf_counter()
    run = jax.jit(functools.partial(trainer.run, num_iterations=config.chunk_iterations)).lower(
        state, jnp.int32(0)).compile()
    compile_s = time.perf_counter() - start
    rollout = jax.jit(lambda p: evaluation.rollout(trainer.env, trainer.env_params,
                                                   evaluation.greedy_q_policy(trainer.network, p),
                                                   splits.scenario_key("validation", config.env), episodes))
    curve, train_s, iteration = [], 0.0, 0
    while iteration * config.num_envs < max_env_steps:
        start = time.perf_counter()
        state, _ = run(state, jnp.int32(iteration))
        jax.block_until_ready(state)
        train_s += time.perf_counter() - start
        iteration += config.chunk_iterations
        success = float(np.mean(np.asarray(rollout(state.params).success)))
        curve.append({"env_steps": iteration * config.num_envs, "train_s": round(train_s, 1), "success": success})
        print(f"{config.algorithm}: {curve[-1]}", file=sys.stderr)
        if success >= threshold:
            break
    reached = curve[-1]["success"] >= threshold
    return {"config": dataclasses.asdict(config), "compile_s": round(compile_s, 1), "reached": reached,
            "env_steps_to_threshold": curve[-1]["env_steps"] if reached else None,
            "seconds_to_threshold": curve[-1]["train_s"] if reached else None, "curve": curve}


def render(record: dict) -> str:
    lines = [f"Greedy success >= {record['threshold']} on {record['episodes']} validation episodes of crossing",
             "", "| learner | env steps to threshold | training seconds to threshold | ratio to PQN |",
             "|---|---|---|---|"]
    pqn_s = record["learners"]["pqn"]["seconds_to_threshold"]
    for name, result in record["learners"].items():
        seconds = result["seconds_to_threshold"]
        ratio = f"{seconds / pqn_s:.1f}x" if seconds and pqn_s else "n/a"
        steps = result["env_steps_to_threshold"]
        lines.append(f"| {name} | {steps if steps else 'not reached'} | "
                     f"{seconds if seconds else 'not reached'} | {ratio} |")
    return "\n".join(lines)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--threshold", type=float, default=0.9)
    parser.add_argument("--episodes", type=int, default=200)
    parser.add_argument("--max-env-steps", type=int, default=120_000, help="per learner; a learner stops there")
    parser.add_argument("--quick", action="store_true", help="tiny budgets, a smoke run")
    parser.add_argument("--no-torch", action="store_true", help="skip the PyTorch loop's timing")
    parser.add_argument("--out", default="benchmarks/results/time_to_threshold.json")
    args = parser.parse_args()
    max_steps = 20_480 if args.quick else args.max_env_steps
    learners = {name: time_to_threshold(TrainConfig(**{**PRESETS[preset], **checks, "eval_episodes": 0}),
                                        args.threshold, args.episodes, max_steps)
                for name, (preset, checks) in LEARNERS.items()}
    dqn = learners["dqn:default"]
    if not args.no_torch and dqn["reached"]:
        try:
            import torch_dqn
        except ImportError:
            print("torch not installed: no PyTorch estimate", file=sys.stderr)
        else:
            rate = torch_dqn.benchmark(steps=200 if args.quick else 800, repeats=REPEATS,
                                        train_every=dqn["config"]["env_steps_per_update"])["env_steps_per_s"]
            learners["torch:sb3-style (estimate)"] = {
                "env_steps_per_s": rate, "reached": True, "estimate": True,
                "env_steps_to_threshold": dqn["env_steps_to_threshold"],
                "seconds_to_threshold": round(dqn["env_steps_to_threshold"] / rate, 1)}
    write_record(args.out, "python benchmarks/time_to_threshold.py" + (" --quick" if args.quick else ""),
                 args.quick, 1, render, threshold=args.threshold, episodes=args.episodes, max_env_steps=max_steps,
                 env="crossing", learners=learners)


if __name__ == "__main__":
    main()
