"""End-to-end DQN throughput: the fused scan against a Python loop of jitted steps.

Run: `make bench-train` (or `python benchmarks/train_throughput.py --quick`). Reports env
steps/s and updates/s of the fused loop at the paper's settings (1 env, batch 32, one
update every 4 env steps, 80x80x3, the Nature network) and at a many-env setting, with
compile time apart; side by side in the same run, a non-fused loop calling jitted
act / step / add / update functions each step, and, if PyTorch is installed, an
SB3-style PyTorch DQN on the NumPy world (benchmarks/torch_dqn.py). Also the update's
achieved FLOP/s against the measured float32 matmul rate. Every side is timed the same
way: a warm-up, then `REPEATS` timed runs of the same number of env steps, the median
reported. Writes benchmarks/results/train_throughput.json with the machine, versions and commit.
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

sys.path.insert(0, os.path.dirname(__file__))
import flops  # noqa: E402
from timing import REPEATS, median_seconds, write_record  # noqa: E402

from jaxplan.agents import common, dqn  # noqa: E402
from jaxplan.agents.config import TrainConfig  # noqa: E402

PAPER = TrainConfig(num_envs=1, batch_size=32, env_steps_per_update=4, buffer_size=20_000, learning_starts=0,
                    total_env_steps=1_000_000, log_every=1_000, checkpoint_every=1_000, double_dqn=False)


def matmul_flops_per_s(size: int = 2048, repeats: int = REPEATS) -> float:
    a = jax.random.normal(jax.random.key(0), (size, size), jnp.float32)
    matmul = jax.jit(lambda x: x @ x)
    jax.block_until_ready(matmul(a))
    return 2 * size**3 / median_seconds(lambda: jax.block_until_ready(matmul(a)), repeats)[0]


def fused(config: TrainConfig, iterations: int, repeats: int) -> dict:
    """The scan: `iterations` vectorised steps with their updates, after a compile."""
    trainer = dqn.make_train(config)
    state = jax.jit(trainer.init)(jax.random.key(0))
    # Fill the buffer past one batch before timing, so every timed iteration updates on schedule.
    start = time.perf_counter()
    run = jax.jit(functools.partial(trainer.run, num_iterations=iterations)).lower(state, jnp.int32(0)).compile()
    compile_s = time.perf_counter() - start
    state, _ = run(state, jnp.int32(0))
    jax.block_until_ready(state)
    seconds, _ = median_seconds(lambda: jax.block_until_ready(run(state, jnp.int32(iterations))), repeats)
    updates = iterations * config.updates_per_iteration / config.iterations_per_update
    return {"env_steps_per_s": iterations * config.num_envs / seconds, "updates_per_s": updates / seconds,
            "compile_s": compile_s}


def unfused(config: TrainConfig, iterations: int, repeats: int) -> dict:
    """A Python loop over jitted act, env step, replay add and update, as a user would write it."""
    trainer = dqn.make_train(config)
    state = jax.jit(trainer.init)(jax.random.key(0))
    net = trainer.network

    @jax.jit
    def act(params, obs, key, epsilon):
        return common.epsilon_greedy(key, net.apply(params, obs), epsilon)

    env_step = jax.jit(functools.partial(dqn._env_step, trainer))
    add = jax.jit(trainer.buffer.add)
    update = jax.jit(functools.partial(dqn.learn_step, trainer, common.hyperparams(trainer.config)))

    def loop(state, first):
        key = jax.random.key(1)
        env_state, obs, replay = state.env_state, state.obs, state.replay
        for i in range(first, first + iterations):
            key, key_act, key_step = jax.random.split(key, 3)
            actions = act(state.params, obs, key_act, 0.1)
            item, (obs, env_state, *_) = env_step(env_state, obs, actions, key_step)
            replay = add(replay, item)
            state = state.replace(replay=replay)
            if i % config.iterations_per_update == 0:
                for _ in range(config.updates_per_iteration):
                    state, _ = update(state)
        return jax.block_until_ready(state.replace(env_state=env_state, obs=obs))

    state = loop(state, 0)  # compiles, and fills the buffer
    seconds, _ = median_seconds(lambda: loop(state, iterations), repeats)
    updates = iterations * config.updates_per_iteration / config.iterations_per_update
    return {"env_steps_per_s": iterations * config.num_envs / seconds, "updates_per_s": updates / seconds}


def update_flops(config: TrainConfig, repeats: int) -> tuple[float, float]:
    """(FLOPs of one update by XLA's cost analysis, seconds per update measured)."""
    trainer = dqn.make_train(config)
    state = jax.jit(trainer.init)(jax.random.key(0))
    fill = jax.jit(functools.partial(trainer.run, num_iterations=64))
    state, _ = fill(state, jnp.int32(0))
    learn = functools.partial(dqn.learn_step, trainer, common.hyperparams(trainer.config))
    compiled = jax.jit(learn).lower(state).compile()
    cost = compiled.cost_analysis()
    cost = cost[0] if isinstance(cost, list) else cost
    jax.block_until_ready(compiled(state))
    seconds, _ = median_seconds(lambda: jax.block_until_ready(compiled(state)), 2 * repeats)
    return float(cost["flops"]), seconds


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="fewer iterations (a smoke run)")
    parser.add_argument("--out", default="benchmarks/results/train_throughput.json")
    args = parser.parse_args()
    scale = 4 if args.quick else 1
    repeats = 2 if args.quick else REPEATS
    settings = {
        "paper (1 env, batch 32, 1 update / 4 steps)": (PAPER, 800 // scale),
        "many envs (64 envs, batch 32, 1 update / 4 steps)": (dataclasses.replace(
            PAPER, num_envs=64, buffer_size=19_200, total_env_steps=640_000, log_every=6_400, checkpoint_every=6_400),
            20 // scale),
    }
    results = {"matmul_flops_per_s": matmul_flops_per_s(repeats=repeats), "settings": {}}
    for name, (config, iterations) in settings.items():
        row = {"fused": fused(config, iterations, repeats), "unfused": unfused(config, iterations, repeats),
               "env_steps_timed": iterations * config.num_envs}
        row["fused_over_unfused"] = row["fused"]["env_steps_per_s"] / row["unfused"]["env_steps_per_s"]
        results["settings"][name] = row
        print(f"{name}: fused {row['fused']['env_steps_per_s']:.0f} env steps/s "
              f"({row['fused']['updates_per_s']:.1f} updates/s, compile {row['fused']['compile_s']:.1f} s), "
              f"unfused {row['unfused']['env_steps_per_s']:.0f} env steps/s, x{row['fused_over_unfused']:.2f}",
              flush=True)
    xla_flops, seconds = update_flops(PAPER, repeats)
    acting = dqn.make_train(PAPER)
    act_flops = jax.jit(lambda p, o: acting.network.apply(p, o)).lower(
        *_params_and_obs(acting)).compile().cost_analysis()
    act_flops = float((act_flops[0] if isinstance(act_flops, list) else act_flops)["flops"])
    forward = flops.forward(PAPER.conv_features, PAPER.hidden)
    per_env_step = flops.per_env_step(PAPER)
    update = (per_env_step - forward) * PAPER.env_steps_per_update
    roofline = results["matmul_flops_per_s"] / per_env_step
    paper_fused = results["settings"][next(iter(settings))]["fused"]["env_steps_per_s"]
    results.update(xla_update_flops=xla_flops, xla_act_flops=act_flops, update_seconds=seconds, update_flops=update,
                   flops_per_env_step=per_env_step, roofline_env_steps_per_s=roofline,
                   fraction_of_roofline=paper_fused / roofline)
    print(f"\nupdate: {update / 1e9:.3f} GFLOP by layer shapes ({xla_flops / 1e9:.3f} by XLA's cost analysis) in "
          f"{seconds * 1e3:.1f} ms = {update / seconds / 1e9:.1f} GFLOP/s; f32 matmul "
          f"{results['matmul_flops_per_s'] / 1e9:.1f} GFLOP/s. {per_env_step / 1e9:.3f} GFLOP per env step at the "
          f"paper's settings: roofline {roofline:.0f} env steps/s; fused reaches {100 * paper_fused / roofline:.0f}%")
    try:
        import torch_dqn

        results["torch"] = torch_dqn.benchmark(steps=800 // scale, repeats=repeats)
        results["fused_over_torch"] = paper_fused / results["torch"]["env_steps_per_s"]
        print(f"PyTorch {results['torch']['version']} SB3-style DQN: {results['torch']['env_steps_per_s']:.0f} env "
              f"steps/s; fused JAX at the paper's settings x{results['fused_over_torch']:.2f}")
    except ImportError as error:
        print(f"PyTorch comparison skipped: {error}")
    from studies import report

    write_record(args.out, "make bench-train", args.quick, repeats, report.train_throughput, **results)


def _params_and_obs(trainer):
    state = jax.jit(trainer.init)(jax.random.key(0))
    return state.params, state.obs


if __name__ == "__main__":
    main()
