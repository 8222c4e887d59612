"""Wall-clock time for each learner to reach a greedy success rate on crossing's validation episodes.

Run: `make bench-threshold` (or `python benchmarks/time_to_threshold.py --quick`). Each learner
(the DQN default preset and the PQN preset, each with the Nature torso and a cheaper one) trains
`--seeds` seeds, one after another, in chunks of about 4,000-5,000 env steps (`LEARNERS`), as
`python -m jaxplan.train` runs its chunks; after every chunk the greedy policy plays
`--episodes` validation episodes of `crossing` (`jaxplan.evaluation.splits`), outside the timed part. A
seed's time to threshold is its wall time up to the first chunk whose greedy success rate reaches
`--threshold`: `seconds_to_threshold` counts the setup (init and compile) with the training,
`seconds_to_threshold_no_compile` the training alone; a learner's is the median over its seeds.
The PyTorch learners (`benchmarks/torch_learners.py`: Stable-Baselines3's DQN with its CNN policy,
and a compact PyTorch PQN) train on the same task through the Gymnasium adapter and are checked
on the same episodes, their setup timed the same way; every env step is charged on every side,
the learning-start steps included. Each row also has the learner's FLOPs per env step
(`flops.per_env_step`) and its success per minute at the threshold (compile included). Writes
benchmarks/results/time_to_threshold.json (a list `rows`) with the machine, versions and commit.
"""

from __future__ import annotations

import argparse
import dataclasses
import functools
import importlib.util
import json
import os
import sys
import time

import jax
import numpy as np

sys.path.insert(0, os.path.dirname(__file__))
# Compile counts here: programs kept from an earlier run (jaxplan.training.program_cache) would hide it.
os.environ["JAXPLAN_PROGRAM_CACHE"] = "off"
import flops  # noqa: E402
from timing import write_record  # noqa: E402

from jaxplan.agents.config import TrainConfig  # noqa: E402
from jaxplan.agents.presets import PRESETS  # noqa: E402
from jaxplan.evaluation import (
    rollouts,
    splits,  # noqa: E402
)
from jaxplan.training import distributed  # noqa: E402
from studies import report  # noqa: E402

# Each learner's preset, checked about as often: every 4,000 env steps for DQN (its default logs every
# 10,000), every 5,120 (10 rollouts) for PQN. Checkpoints are not written here. Each algorithm runs with the
# Nature torso and with a cheaper one (half the channels, half the hidden width: a third of the FLOPs),
# so the default torso is picked from measured time, not from FLOPs alone.
SMALL_TORSO = dict(conv_features=(16, 32, 32), hidden=256)
DQN_CHECKS = dict(log_every=4_000, checkpoint_every=200_000)
LEARNERS = {
    "dqn:default": ("default", DQN_CHECKS),
    "dqn:small-torso": ("default", {**DQN_CHECKS, **SMALL_TORSO}),
    "pqn:nature-torso": ("pqn", dict(conv_features=(32, 64, 64), hidden=512)),
    "pqn:small-torso": ("pqn", SMALL_TORSO),
}


def time_to_threshold(config: TrainConfig, threshold: float, episodes: int, max_env_steps: int,
                      seeds: int) -> dict:
    """The learner's row: each seed's curve, and the median over seeds of its time to threshold
    (None unless every seed reached it). One compile serves every seed here; each seed is charged
    it, as a run of its own would be."""
    # The CLI's program on one device (jaxplan.training.distributed), one member.
    mesh = distributed.make_mesh(1)
    trainer = distributed.sharded_trainer(config, mesh)
    init = functools.partial(distributed.sharded_init, trainer, mesh)
    start = time.perf_counter()
    state = init(np.asarray(jax.random.key_data(jax.random.key(0)))[None])
    run = distributed.sharded_run(trainer, mesh, state, config.chunk_iterations, False).lower(
        state, np.int32(0), None).compile()
    compile_s = time.perf_counter() - start
    rollout = jax.jit(lambda p: rollouts.rollout(trainer.env, trainer.env_params,
                                                   rollouts.greedy_q_policy(trainer.network, p),
                                                   splits.scenario_key("validation", config.env), episodes))
    per_seed = []
    for seed in range(seeds):
        state = init(np.asarray(jax.random.key_data(jax.random.key(seed)))[None])
        curve, train_s, iteration = [], 0.0, 0
        while iteration * config.num_envs < max_env_steps:
            start = time.perf_counter()
            state, _ = run(state, np.int32(iteration), None)
            jax.block_until_ready(state)
            train_s += time.perf_counter() - start
            iteration += config.chunk_iterations
            success = float(np.mean(np.asarray(rollout(jax.tree.map(lambda x: x[0], state.params)).success)))
            curve.append({"env_steps": iteration * config.num_envs, "train_s": round(train_s, 1),
                          "success": success})
            print(f"{config.algorithm} seed {seed}: {curve[-1]}", file=sys.stderr)
            if success >= threshold:
                break
        reached = curve[-1]["success"] >= threshold
        per_seed.append({"seed": seed, "reached": reached, "curve": curve, "setup_s": round(compile_s, 1),
                         "env_steps_to_threshold": curve[-1]["env_steps"] if reached else None,
                         "seconds_to_threshold": round(compile_s + curve[-1]["train_s"], 1) if reached else None,
                         "seconds_to_threshold_no_compile": curve[-1]["train_s"] if reached else None,
                         "success_at_threshold": curve[-1]["success"] if reached else None})
    return {"algorithm": config.algorithm, "framework": "jax", "torso": torso(config), "estimate": False,
            "flops_per_env_step": flops.per_env_step(config), "compile_s": round(compile_s, 1),
            **summary(per_seed), "config": dataclasses.asdict(config)}


def summary(per_seed: list[dict]) -> dict:
    """A row's medians over its seeds (None unless every seed reached the threshold) and its seeds."""
    reached = all(s["reached"] for s in per_seed)
    median = lambda key: float(np.median([s[key] for s in per_seed])) if reached else None  # noqa: E731
    seconds = median("seconds_to_threshold")
    return {"reached": reached, "env_steps_to_threshold": median("env_steps_to_threshold"),
            "seconds_to_threshold": seconds,
            "seconds_to_threshold_no_compile": median("seconds_to_threshold_no_compile"),
            "success_per_minute": round(median("success_at_threshold") / (seconds / 60), 3) if reached else None,
            "seeds": per_seed}


def cold_setup(per_seed: list[dict]) -> list[dict]:
    """Every PyTorch seed charged the first seed's setup, as a run of its own would pay it: seeds after the first
    find the adapter's JAX programs compiled in this process (their measured setup is kept beside)."""
    cold = per_seed[0]["setup_s"]
    out = []
    for s in per_seed:
        bare = s["seconds_to_threshold_no_compile"]
        out.append({**s, "setup_s_measured": s["setup_s"], "setup_s": cold,
                    "seconds_to_threshold": round(cold + bare, 1) if s["reached"] else None})
    return out


def torso(config: TrainConfig) -> str:
    return f"conv {'-'.join(map(str, config.conv_features))}, dense {config.hidden}"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--threshold", type=float, default=0.95)
    parser.add_argument("--episodes", type=int, default=200)
    parser.add_argument("--max-env-steps", type=int, default=100_000, help="per learner; a learner stops there")
    parser.add_argument("--quick", action="store_true", help="tiny budgets, a smoke run")
    parser.add_argument("--seeds", type=int, default=3, help="seeds per learner, one after another; medians reported")
    parser.add_argument("--no-torch", action="store_true", help="skip the PyTorch learners")
    parser.add_argument("--out", default="benchmarks/results/time_to_threshold.json")
    args = parser.parse_args()
    max_steps = 20_480 if args.quick else args.max_env_steps
    seeds = 1 if args.quick else args.seeds
    rows = []
    for name, (preset, overrides) in LEARNERS.items():
        config = TrainConfig(**{**PRESETS[preset], **overrides, "eval_episodes": 0})
        rows.append({"learner": name, "preset": preset,
                     **time_to_threshold(config, args.threshold, args.episodes, max_steps, seeds)})
        print(json.dumps({k: v for k, v in rows[-1].items() if k not in ("seeds", "config")}), flush=True)
    if args.no_torch:
        pass
    elif importlib.util.find_spec("torch") is None or importlib.util.find_spec("stable_baselines3") is None:
        print("torch or stable-baselines3 not installed: no PyTorch rows", file=sys.stderr)
    else:
        import torch
        import torch_learners

        for name, (peer_name, torso_text, learn) in torch_learners.LEARNERS.items():
            # The JAX row that trains the same preset: its config, FLOPs and checks are this row's.
            peer = next(r for r in rows if r["learner"] == peer_name)
            per_seed = cold_setup([learn(seed, args.threshold, args.episodes, max_steps) for seed in range(seeds)])
            rows.append({"learner": name, "preset": peer["preset"], "algorithm": peer["algorithm"],
                         "framework": "torch", "torch": torch.__version__, "torso": torso_text, "estimate": False,
                         "flops_per_env_step": peer["flops_per_env_step"],
                         "compile_s": float(np.median([s["setup_s"] for s in per_seed])), **summary(per_seed),
                         "config": peer["config"]})
            print(json.dumps({k: v for k, v in rows[-1].items() if k not in ("seeds", "config")}), flush=True)
    write_record(args.out, "python benchmarks/time_to_threshold.py" + (" --quick" if args.quick else ""),
                 args.quick, 1, report.threshold, threshold=args.threshold, episodes=args.episodes,
                 max_env_steps=max_steps, env="crossing", rows=rows)


if __name__ == "__main__":
    main()
