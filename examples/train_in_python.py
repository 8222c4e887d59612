"""Train a PQN planner from Python, with no CLI or run folder, and measure its greedy success rate.

`make_train(config)` gives a Trainer whose `train(key)` is the whole run as one pure function, so
`jax.jit(trainer.train)(key)` compiles it once and runs it to the end. The greedy policy is then
played on crossing's validation episodes (`jaxplan.evaluation.splits`), each to its end.
The full run is the "pqn" preset (about 100,000 env steps: minutes on a laptop CPU); --quick
trains a toy network for a few hundred steps, so expect a success rate near zero there.

Run:  python examples/train_in_python.py [--quick]
"""

import sys
import time

import jax

import jaxplan
from jaxplan import TrainConfig, make_train
from jaxplan.evaluation import rollouts, splits

QUICK = dict(num_envs=8, rollout_steps=4, num_minibatches=4, total_env_steps=256, log_every=256,
             checkpoint_every=256, conv_features=(4, 4, 4), hidden=16)


def main(quick: bool = False) -> None:
    config = TrainConfig(**{**jaxplan.PRESETS["pqn"], "env": "crossing", **(QUICK if quick else {})})
    trainer = make_train(config)
    started = time.perf_counter()
    state, metrics = jax.jit(trainer.train)(jax.random.key(0))
    jax.block_until_ready(state.params)
    loss = metrics["loss"][metrics["updated"]]
    print(f"trained {config.total_env_steps} env steps in {time.perf_counter() - started:.1f} s; "
          f"last loss {float(loss[-1]):.4f}")

    episodes = 16 if quick else 200
    policy = rollouts.greedy_q_policy(trainer.network, state.params)
    stats = jax.jit(lambda key: jaxplan.rollout(trainer.env, trainer.env_params, policy, key, episodes))(
        splits.scenario_key("validation", "crossing"))
    summary = rollouts.summarise(stats, dt=float(trainer.env_params.dt))
    print(f"greedy on {episodes} validation episodes: collision rate {summary['collision_rate']:.2f}, "
          f"timeout rate {summary['timeout_rate']:.2f}")
    print(f"success rate: {summary['success_rate']:.3f} (95% CI {summary['success_ci95']})")


if __name__ == "__main__":
    main(quick="--quick" in sys.argv)
