# The noiseless rerun's three members fine-tuned on the tracks (init_params), exploration from 0.1, half the
# budget, noise below "high": chosen after both runs on tracks from scratch lost on validation.
# Train it from the repository root: python -m jaxplan.train --config studies/sensing/configs/mixture-pqn-tracks-finetune.yaml --num-seeds 3 --run-dir runs/mixture-pqn-tracks-finetune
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
total_env_steps: 245760
log_every: 20480
checkpoint_every: 245760
eval_episodes: 200
init_params: docs/runs/mixture-pqn-rerun
epsilon_start: 0.1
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
