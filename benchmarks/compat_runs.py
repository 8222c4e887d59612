"""jaxplan with its neighbours, end to end: short training runs through each adapter.

Run: `make bench-compat` (installs rejax and stable-baselines3 first) or
`python benchmarks/compat_runs.py [--quick]`. Three runs, each timed from the start of training
(compile included: that is what a user waits for) to its end:

- **gymnax CartPole-v1 with jaxplan's trainer** (`--preset cartpole-pqn`), then with the same
  preset and the 256x256 MLP: greedy returns on 100 validation episodes each.
- **rejax's PPO on a jaxplan env** through `jaxplan.compat.gymnax.LegacyStep` (gymnax 0.x's step,
  which rejax expects), with the flat sensor `jaxplan.world.features.relative_state`: greedy success on
  200 validation episodes of `crossing` (`jaxplan.evaluation.splits`).
- **Stable-Baselines3's PPO on the Gymnasium adapter** (`gymnasium.make("jaxplan/crossing-v0")`
  with the same flat sensor, 8 envs in SB3's DummyVecEnv): deterministic success on 100 episodes
  of Gymnasium seeds 10,000 to 10,099 (not the validation split: SB3 evaluates through Gymnasium).

Each is one run of one seed: these show that the paths work and what they cost, not which
algorithm is best. Writes benchmarks/results/compat.json with the machine, versions and commit.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import os
import sys
import tempfile
import time

import jax
import jax.numpy as jnp

sys.path.insert(0, os.path.dirname(__file__))
from timing import write_record  # noqa: E402

import jaxplan  # noqa: E402
from jaxplan.agents.config import read_config  # noqa: E402
from jaxplan.cli import train as train_cli  # noqa: E402
from jaxplan.compat.gymnax import LegacyStep  # noqa: E402
from jaxplan.evaluation import rollouts, splits
from jaxplan.world import features
from studies import report  # noqa: E402


def cartpole(mlp: str, quick: bool) -> dict:
    """jaxplan's trainer on gymnax's CartPole through the CLI's own loop."""
    flags = ["--preset", "cartpole-pqn", "--mlp-features", mlp, "--eval-episodes", "100"]
    if quick:
        flags += ["--total-env-steps", "65536"]
    with tempfile.TemporaryDirectory() as run_dir:
        start = time.perf_counter()
        assert train_cli.main(flags + ["--run-dir", run_dir]) == 0
        seconds = time.perf_counter() - start
        config = read_config(run_dir)
        with open(os.path.join(run_dir, "eval.json")) as f:
            summary = json.load(f)["seed_0"]["gymnax:CartPole-v1"]
    return {"path": "jaxplan trainer on gymnax", "env": "gymnax:CartPole-v1", "learner": f"jaxplan PQN, MLP {mlp}",
            "env_steps": config.total_env_steps, "wall_s": round(seconds, 1), "episodes": summary["episodes"],
            "metric": "greedy mean return", "value": round(summary["mean_return"], 1),
            "interval95": [round(v, 1) for v in summary["return_ci95"]]}


def _flat_crossing():
    env, params = jaxplan.make("crossing")
    return dataclasses.replace(env, sensor=features.relative_state), params


def rejax_ppo(quick: bool) -> dict:
    from rejax import PPO

    env, params = _flat_crossing()
    steps = 50_000 if quick else 200_000
    algo = PPO.create(env=LegacyStep(env), env_params=params, total_timesteps=steps, eval_freq=steps,
                      num_envs=16, num_steps=128, learning_rate=3e-4, skip_initial_evaluation=True)
    start = time.perf_counter()
    state, _ = jax.jit(algo.train)(jax.random.key(0))
    jax.block_until_ready(state)
    seconds = time.perf_counter() - start
    act = algo.make_act(state)
    policy = lambda keys, obs, states: jax.vmap(act)(obs, keys).astype(jnp.int32)  # noqa: E731
    stats = jax.jit(lambda key: rollouts.rollout(env, params, policy, key, 200))(
        splits.scenario_key("validation", "crossing"))
    summary = rollouts.summarise(stats, dt=float(params.dt))
    return {"path": "rejax on a jaxplan env", "env": "crossing (flat sensor)", "learner": "rejax PPO",
            "env_steps": steps, "wall_s": round(seconds, 1), "episodes": summary["episodes"],
            "metric": "greedy success rate (validation)", "value": summary["success_rate"],
            "interval95": summary["success_ci95"]}


def sb3_ppo(quick: bool) -> dict:
    import gymnasium
    from stable_baselines3 import PPO
    from stable_baselines3.common.env_util import make_vec_env

    from jaxplan.compat.gymnasium import GymnasiumEnv, register_envs

    register_envs()
    env, params = _flat_crossing()
    steps = 16_384 if quick else 131_072
    vec = make_vec_env(lambda: GymnasiumEnv(env, params), n_envs=8, seed=0)
    model = PPO("MlpPolicy", vec, n_steps=256, batch_size=256, learning_rate=3e-4, seed=0, device="cpu", verbose=0)
    start = time.perf_counter()
    model.learn(total_timesteps=steps)
    seconds = time.perf_counter() - start
    assert gymnasium.spec("jaxplan/crossing-v0") is not None  # the registered id SB3 users would name
    single = GymnasiumEnv(env, params)
    successes = 0
    for seed in range(10_000, 10_100):
        obs, _ = single.reset(seed=seed)
        while True:
            action, _ = model.predict(obs, deterministic=True)
            obs, _, terminated, truncated, info = single.step(int(action))
            if terminated or truncated:
                successes += bool(info["success"])
                break
    low, high = rollouts.wilson_interval(successes, 100)
    return {"path": "SB3 on the Gymnasium adapter", "env": "crossing (flat sensor)", "learner": "SB3 PPO",
            "env_steps": steps, "wall_s": round(seconds, 1), "episodes": 100,
            "metric": "deterministic success rate (Gymnasium seeds)", "value": successes / 100,
            "interval95": [round(low, 4), round(high, 4)]}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="shorter runs, for a smoke test")
    parser.add_argument("--out", default=os.path.join(os.path.dirname(__file__), "results", "compat.json"))
    args = parser.parse_args()
    rows = [cartpole("64,64", args.quick), cartpole("256,256", args.quick), rejax_ppo(args.quick),
            sb3_ppo(args.quick)]
    write_record(args.out, "python benchmarks/compat_runs.py" + (" --quick" if args.quick else ""), args.quick, 1,
                 lambda record: report.compat(record), rows=rows)


if __name__ == "__main__":
    main()
