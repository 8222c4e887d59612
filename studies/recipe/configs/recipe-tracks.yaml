# The recipe as the study's sweeps left it (studies/recipe/README.md), trained on its world's tracks under randomised
# sensing noise: the sensing study's tracks configuration (studies/sensing/configs/mixture-pqn-tracks.yaml) with the
# parameters' average at 0.99 (sweep 1) and the trap drawn four times as often (sweep 2). The noisy half of the bar.
# Train it from the repository root: cd studies/recipe && make check-noisy
env: mixture
algorithm: pqn
num_envs: 64
rollout_steps: 16
num_epochs: 1
num_minibatches: 32
q_lambda: 0.65
layer_norm: true
gamma: 0.99
epsilon_fraction: 0.2
conv_features: [16, 32, 32]
hidden: 256
total_env_steps: 491520
log_every: 20480
checkpoint_every: 204800
eval_episodes: 200
params_ema: 0.99
env_overrides:
- - channels
  - [obstacles+outside, obstacles_motion+outside, path+goal]
- [time_weight, 1.0]
- [deviation_weight, 0.2]
- [proximity_weight, 4.0]
- [sensing_position_noise, 0.12]
- [sensing_miss_probability, 0.2]
- [sensing_false_positive_rate, 0.02]
- [sensing_latency, 2]
- [sensing_pose_noise, 0.05]
- [max_sensing_latency, 2]
- [sensing_randomise, 1.0]
- [sensing_tracker, 1.0]
- [mixture_trap_weight, 4.0]
