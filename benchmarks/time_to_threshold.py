"""Wall-clock time for each learner to reach a greedy success rate on crossing's validation episodes.

Run: `make bench-threshold` (or `python benchmarks/time_to_threshold.py --quick`). Each learner
(the DQN default preset and the PQN preset, each with the Nature torso and a cheaper one) trains
`--seeds` seeds, one after another, in chunks of about 4,000-5,000 env steps (`LEARNERS`), as
`python -m jaxplan.train` runs its chunks; after every chunk the greedy policy plays
`--episodes` validation episodes of `crossing` (`jaxplan.evaluation.splits`), outside the timed part. A
seed's time to threshold is its training wall time, compile excluded (reported apart), up to
the first chunk whose greedy success rate reaches `--threshold`; a learner's is the median over
its seeds. The PyTorch baseline (`benchmarks/torch_dqn.py`) times the loop but does not learn
the task (its rewards are simplified), so its row is an estimate, labelled as one: the DQN
default's median env steps to threshold at the PyTorch loop's env steps/s measured in the same
run. Each row also has the learner's FLOPs per env step (`flops.per_env_step`) and its success
per training minute at the threshold. Writes benchmarks/results/time_to_threshold.json (a list
`rows`) with the machine, versions and commit.
"""

from __future__ import annotations

import argparse
import dataclasses
import functools
import os
import sys
import time

import jax
import numpy as np

sys.path.insert(0, os.path.dirname(__file__))
import flops  # noqa: E402
from timing import REPEATS, write_record  # noqa: E402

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
    (None unless every seed reached it). One compile serves every seed."""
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
        per_seed.append({"seed": seed, "reached": reached, "curve": curve,
                         "env_steps_to_threshold": curve[-1]["env_steps"] if reached else None,
                         "seconds_to_threshold": curve[-1]["train_s"] if reached else None,
                         "success_at_threshold": curve[-1]["success"] if reached else None})
    reached = all(s["reached"] for s in per_seed)
    median = lambda key: float(np.median([s[key] for s in per_seed])) if reached else None  # noqa: E731
    seconds = median("seconds_to_threshold")
    return {"algorithm": config.algorithm, "framework": "jax", "torso": torso(config), "estimate": False,
            "flops_per_env_step": flops.per_env_step(config), "compile_s": round(compile_s, 1), "reached": reached,
            "env_steps_to_threshold": median("env_steps_to_threshold"), "seconds_to_threshold": seconds,
            "success_per_minute": round(median("success_at_threshold") / (seconds / 60), 3) if reached else None,
            "seeds": per_seed, "config": dataclasses.asdict(config)}


def torso(config: TrainConfig) -> str:
    return f"conv {'-'.join(map(str, config.conv_features))}, dense {config.hidden}"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--threshold", type=float, default=0.95)
    parser.add_argument("--episodes", type=int, default=200)
    parser.add_argument("--max-env-steps", type=int, default=100_000, help="per learner; a learner stops there")
    parser.add_argument("--quick", action="store_true", help="tiny budgets, a smoke run")
    parser.add_argument("--seeds", type=int, default=3, help="seeds per learner, one after another; medians reported")
    parser.add_argument("--no-torch", action="store_true", help="skip the PyTorch loop's timing")
    parser.add_argument("--out", default="benchmarks/results/time_to_threshold.json")
    args = parser.parse_args()
    max_steps = 20_480 if args.quick else args.max_env_steps
    rows = []
    for name, (preset, overrides) in LEARNERS.items():
        config = TrainConfig(**{**PRESETS[preset], **overrides, "eval_episodes": 0})
        row = {"learner": name, "preset": preset,
               **time_to_threshold(config, args.threshold, args.episodes, max_steps, 1 if args.quick else args.seeds)}
        rows.append(row)
    dqn = next(row for row in rows if row["learner"] == "dqn:default")
    if not args.no_torch and dqn["reached"]:
        try:
            import torch_dqn
        except ImportError:
            print("torch not installed: no PyTorch estimate", file=sys.stderr)
        else:
            rate = torch_dqn.benchmark(steps=200 if args.quick else 800, repeats=REPEATS,
                                        train_every=dqn["config"]["env_steps_per_update"])["env_steps_per_s"]
            seconds = round(dqn["env_steps_to_threshold"] / rate, 1)  # the DQN's median env steps
            rows.append({"learner": "torch:sb3-style (estimate)", "preset": "default", "config": dqn["config"],
                         "algorithm": "dqn", "framework": "torch", "torso": dqn["torso"], "estimate": True,
                         "flops_per_env_step": dqn["flops_per_env_step"], "env_steps_per_s": rate, "reached": True,
                         "env_steps_to_threshold": dqn["env_steps_to_threshold"], "seconds_to_threshold": seconds,
                         "success_per_minute": None})
    write_record(args.out, "python benchmarks/time_to_threshold.py" + (" --quick" if args.quick else ""),
                 args.quick, 1, report.threshold, threshold=args.threshold, episodes=args.episodes,
                 max_env_steps=max_steps, env="crossing", rows=rows)


if __name__ == "__main__":
    main()
