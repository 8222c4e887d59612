"""A learning-rate sweep trained in ONE compiled program: `jax.vmap` over keys and hyperparameters.

The numeric knobs a learner reads (learning rate, gamma, epsilon schedule, ...) are traced inputs,
`jaxplan.agents.common.Hyperparams`, not constants of its program. Stack one per setting, vmap
`trainer.train` over them and their keys, and every setting trains side by side from one compile;
every member gets the same seed (common random numbers), so they differ only in their rate.
`python -m jaxplan.sweep --set learning_rate=...` does the same (jaxplan.training.sweep.member_inputs)
and writes run folders; here it is by hand. The full sweep is three pqn-preset runs at once (many
minutes on a CPU, where an accelerator pays); --quick trains toy networks for a few rollouts.

Run:  python examples/sweep_with_vmap.py [--quick]
"""

import dataclasses
import sys

import jax
import jax.numpy as jnp

import jaxplan
from jaxplan import TrainConfig, make_train
from jaxplan.agents.common import hyperparams
from jaxplan.evaluation import rollouts, splits

QUICK = dict(num_envs=8, rollout_steps=4, num_minibatches=4, total_env_steps=64, log_every=64,
             checkpoint_every=64, conv_features=(4, 4, 4), hidden=16)


def main(quick: bool = False) -> None:
    config = TrainConfig(**{**jaxplan.PRESETS["pqn"], **(QUICK if quick else {})})
    trainer = make_train(config)
    rates = (1e-4, 5e-4, 2e-3)
    hypers = jax.tree.map(lambda *leaves: jnp.stack(leaves), *[
        hyperparams(dataclasses.replace(config, learning_rate=rate)) for rate in rates])
    keys = jnp.stack([jax.random.key(config.seed)] * len(rates))
    state, _ = jax.jit(jax.vmap(trainer.train))(keys, hypers)  # params gain a leading (len(rates),) axis

    episodes = 8 if quick else 200

    def judge(params):  # one member's greedy success rate and mean return on crossing's validation episodes
        stats = jaxplan.rollout(trainer.env, trainer.env_params, rollouts.greedy_q_policy(trainer.network, params),
                                splits.scenario_key("validation", config.env), episodes)
        return jnp.mean(stats.success.astype(jnp.float32)), jnp.mean(stats.episode_return)

    success, returns = jax.jit(jax.vmap(judge))(state.params)  # every member's episodes in one program too
    for rate, rate_success, rate_return in zip(rates, success, returns):
        print(f"learning_rate {rate:g}: success rate {float(rate_success):.3f}, mean return {float(rate_return):.2f}")
    best = int(jnp.lexsort((returns, success))[-1])  # the most successes, ties broken by return
    print(f"best learning rate {rates[best]:g}: success rate {float(success[best]):.3f} "
          f"on {episodes} validation episodes")


if __name__ == "__main__":
    main(quick="--quick" in sys.argv)
