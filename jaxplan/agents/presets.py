"""The named starting points of `TrainConfig` (`jaxplan train --preset NAME`): the paper's, and tuned recipes.

A preset is a dict of TrainConfig fields; flags and `--config` files override it. Study configs
(the sensing study's runs, fine-tunes of committed runs) live with their study as YAML files beside
the package, not here: a preset names no file.
"""

from __future__ import annotations

_MIXTURE_PQN = dict(env="mixture", algorithm="pqn", num_envs=64, rollout_steps=16, num_epochs=1, num_minibatches=32,
                    q_lambda=0.65, layer_norm=True, gamma=0.99, epsilon_fraction=0.2, conv_features=(16, 32, 32),
                    hidden=256, total_env_steps=491_520, log_every=20_480, checkpoint_every=204_800, eval_episodes=200)
"""The mixture-pqn recipe's learner and budget (the sensing study's configs start from it too)."""
_MIXTURE_PQN_ENV = (("channels", ("obstacles+outside", "obstacles_motion+outside", "path+goal")),
                    ("time_weight", 1.0), ("deviation_weight", 0.2), ("proximity_weight", 4.0))
_PQN = dict(algorithm="pqn", num_envs=32, rollout_steps=16, num_epochs=1, num_minibatches=16, q_lambda=0.65,
            layer_norm=True, conv_features=(16, 32, 32), hidden=256, total_env_steps=102_400, epsilon_fraction=0.1,
            log_every=5_120, checkpoint_every=51_200)

PRESETS: dict[str, dict] = {
    "default": {},
    # The paper's figures: batch 32, replay 200,000, 6,000,000 updates of plain SGD on the squared TD
    # error, one update every 4 env steps (24,000,000 env steps), Nature-size network.
    "paper": dict(num_envs=1, batch_size=32, buffer_size=200_000, total_env_steps=24_000_000,
                  env_steps_per_update=4, optimizer="sgd", learning_rate=2.5e-3, loss="squared",
                  double_dqn=False, learning_starts=50_000, target_update_period=2_500, gamma=0.99,
                  epsilon_fraction=0.04, log_every=100_000, checkpoint_every=1_000_000),
    # PQN on crossing: 32 envs x 16 steps a rollout, one pass of 16 minibatches of 32 over it (a gradient
    # step per 32 env steps, a quarter of the default DQN's), Q(lambda 0.65) targets, LayerNorm, no replay;
    # epsilon down over the first 10,240 env steps. One pass and the short decay were chosen on validation
    # (docs/ablations/pqn_crossing_tuning.json); the small torso (half the Nature torso's channels and
    # hidden width, a third of its FLOPs) by time to 95% validation success (docs/compute_per_step.md).
    "pqn": _PQN,
    # The first run (`make train`): the pqn preset with a checkpoint every 10,240 env steps, so a stopped run has
    # lost at most a few seconds; about 95% greedy success on crossing's validation episodes within minutes on
    # two CPU cores (README, "Quickstart").
    "quickstart": dict(_PQN, checkpoint_every=10_240),
    # One policy for every suite scenario, the trap included: episodes drawn uniformly from the
    # seven and from trap_escape, the trap with exploring starts (env "mixture"); 3-step returns, six
    # times the default's experience, and gamma 0.99: at 0.98 staying stuck in the trap's U is worth
    # more than the detour out of it under the default reward (README, "Evaluation").
    "mixture": dict(env="mixture", num_envs=32, total_env_steps=1_200_000, learning_starts=20_000,
                    env_steps_per_update=16, buffer_size=200_000, gamma=0.99, n_step=3,
                    target_update_period=1_000, epsilon_fraction=0.2, log_every=20_000,
                    checkpoint_every=100_000, eval_episodes=500),
    # The mixture with PQN: the pqn preset's learner with the small torso, gamma 0.99 (the trap's detour, as
    # above) and 64 envs, so each rollout draws from every component; obstacle motion drawn into the image, a
    # time cost of 1 per s, a deviation weight of 0.2 and a price on close passes (proximity_weight 4). Each
    # chosen on validation (docs/ablations/README.md; the last two in one program against its unpriced twin:
    # mean greedy success over the suite 94.1% against 79.6%, one seed each).
    "mixture-pqn": dict(**_MIXTURE_PQN, env_overrides=_MIXTURE_PQN_ENV),
    # gymnax's CartPole-v1 with PQN, as in rejax's CartPole setting (16 envs x 128 steps, 5 epochs) with a 64x64
    # LayerNorm MLP; reaches a greedy 500 on every validation episode in seconds (benchmarks/compat_runs.py).
    "cartpole-pqn": dict(env="gymnax:CartPole-v1", algorithm="pqn", mlp_features=(64, 64), layer_norm=True,
                         optimizer="radam", num_envs=16, rollout_steps=128, num_epochs=5, num_minibatches=16,
                         learning_rate=3e-4, q_lambda=0.9, gamma=0.99, epsilon_end=0.05, epsilon_fraction=0.1,
                         total_env_steps=491_520, log_every=32_768, checkpoint_every=491_520, eval_episodes=100),
}

DESCRIPTIONS: dict[str, str] = {
    "default": "DQN on crossing, 200,000 env steps: the paper's learner with a replay of 100,000 and double DQN",
    "paper": "the paper's figures: batch 32, replay 200,000, 6,000,000 SGD updates on the squared TD error",
    "pqn": "PQN on crossing: online Q(lambda) over 32 envs, LayerNorm, the small torso, no replay",
    "quickstart": "the pqn preset with a checkpoint every 10,240 env steps: the first run (make train)",
    "mixture": "DQN for every suite scenario at once (the mixture), 1,200,000 env steps, 3-step returns",
    "mixture-pqn": "PQN for every suite scenario at once, 491,520 env steps, motion in the image, a proximity price",
    "cartpole-pqn": "PQN on gymnax's CartPole-v1 with an MLP, as in rejax's CartPole setting",
}
"""One line per preset, for `jaxplan train --help` (a test keeps every preset described)."""
