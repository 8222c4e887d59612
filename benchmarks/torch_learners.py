"""PyTorch learners trained on the ball world until their greedy policy reaches a success rate.

Two peers of jaxplan's learners, each trained on `crossing` through the Gymnasium adapter
(`jaxplan.compat.gymnasium`), its real rewards included, and checked, as `time_to_threshold.py`
checks the JAX learners, on the same validation episodes (`rollouts.rollout` of the split's key,
the network called through `jax.pure_callback`):

- `sb3_dqn`: Stable-Baselines3's DQN with its `CnnPolicy` (the Nature torso), what a PyTorch user
  picks, on 16 envs (SB3's `DummyVecEnv`), with the default preset's numbers: replay 100,000,
  learning starts 10,000, batch 32, a gradient step per 8 env steps, gamma 0.97, Adam 5e-4,
  gradient norm 10, epsilon 1 -> 0.02 over a quarter of 200,000 env steps, the target copied every
  4,000 env steps (500 updates). Where SB3 differs it is left as SB3 does it, since that is what its users
  run: its DQN is not double DQN, it draws one exploration coin per vectorised step for all 16 envs, and
  its `DummyVecEnv` steps the 16 envs one after another (16 JAX calls a step).
- `torch_pqn`: a compact PQN in PyTorch with the `pqn` preset's numbers (32 envs in one
  `GymnasiumVectorEnv`, rollouts of 16 steps, Peng's Q(lambda 0.65) targets, one pass of 16
  minibatches, the small torso with LayerNorm, epsilon over 10,240 env steps, Huber loss). PyTorch's own
  layer initialisation and LayerNorm epsilon (1e-5) are kept, where flax uses LeCun-normal kernels and 1e-6.

Every env step counts, the learning-start steps included, on every side. A seed's setup (building
the envs, compiling the adapter's JAX programs, building the network) is timed apart from its
training; checks are outside both.
"""

from __future__ import annotations

import time

import jax
import numpy as np
import torch
from torch import nn

from jaxplan.compat.by_name import make
from jaxplan.compat.gymnasium import GymnasiumEnv, GymnasiumVectorEnv
from jaxplan.evaluation import rollouts, splits

ENV = "crossing"


def validation_success(act, episodes: int) -> float:
    """Greedy success of `act` (uint8 observations (B, 80, 80, C) -> int actions (B,), NumPy) on the
    first `episodes` validation episodes of crossing: the episodes the JAX learners are checked on."""
    env, params = make(ENV)

    def policy(keys, obs, states):
        shape = jax.ShapeDtypeStruct(obs.shape[:1], np.int32)
        return jax.pure_callback(lambda o: np.asarray(act(np.asarray(o)), np.int32), shape, obs)

    stats = jax.jit(lambda key: rollouts.rollout(env, params, policy, key, episodes))(
        splits.scenario_key("validation", ENV))
    return float(np.mean(np.asarray(stats.success)))


class Clock:
    """Setup, training and check time of one seed: `train_s` excludes both the setup and the checks."""

    def __init__(self):
        self.start = time.perf_counter()
        self.setup_s: float | None = None
        self.checks_s = 0.0

    def setup_done(self) -> None:
        self.setup_s = time.perf_counter() - self.start

    @property
    def train_s(self) -> float:
        return time.perf_counter() - self.start - self.setup_s - self.checks_s


def _check(clock: Clock, curve: list, env_steps: int, act, episodes: int, name: str, seed: int) -> float:
    train_s = clock.train_s
    begin = time.perf_counter()
    success = validation_success(act, episodes)
    clock.checks_s += time.perf_counter() - begin
    curve.append({"env_steps": env_steps, "train_s": round(train_s, 1), "setup_s": round(clock.setup_s, 1),
                  "success": success})
    print(f"{name} seed {seed}: {curve[-1]}", flush=True)
    return success


def sb3_dqn(seed: int, threshold: float, episodes: int, max_env_steps: int, check_every: int = 4_000) -> dict:
    """One seed of Stable-Baselines3's DQN until its greedy success reaches `threshold` or `max_env_steps`."""
    from stable_baselines3 import DQN
    from stable_baselines3.common.callbacks import BaseCallback
    from stable_baselines3.common.vec_env import DummyVecEnv

    clock = Clock()
    num_envs = 16
    env, params = make(ENV)
    vec = DummyVecEnv([lambda: GymnasiumEnv(env, params) for _ in range(num_envs)])
    vec.seed(seed)
    model = DQN("CnnPolicy", vec, learning_rate=5e-4, buffer_size=100_000, learning_starts=10_000, batch_size=32,
                gamma=0.97, train_freq=1, gradient_steps=2, target_update_interval=4_000, exploration_fraction=0.25,
                exploration_initial_eps=1.0, exploration_final_eps=0.02, max_grad_norm=10.0, seed=seed,
                device="cpu", verbose=0)
    # SB3 decays epsilon over the `total_timesteps` given to learn; the preset's run is 200,000 env steps.
    total = 200_000
    curve: list = []

    def act(obs: np.ndarray) -> np.ndarray:
        with torch.no_grad():
            q = model.policy.q_net(torch.from_numpy(np.array(obs)).permute(0, 3, 1, 2))
        return q.argmax(-1).numpy()

    class Checks(BaseCallback):
        def _on_step(self) -> bool:
            if clock.setup_s is None:  # the first vectorised step: envs reset, JAX programs compiled
                clock.setup_done()
            steps = self.num_timesteps
            if steps % check_every == 0:
                model.policy.set_training_mode(False)
                success = _check(clock, curve, steps, act, episodes, "sb3-dqn", seed)
                model.policy.set_training_mode(True)
                return success < threshold and steps < max_env_steps
            return True

    model.learn(total_timesteps=total, callback=Checks())
    return _seed_row(seed, curve, threshold)


class SmallTorso(nn.Module):
    """jaxplan's small torso with LayerNorm (PQN's network): convs 16-32-32 (8/4, 4/2, 3/1), dense 256,
    each hidden layer normalised before its ReLU (per pixel over channels for the convs)."""

    def __init__(self, channels: int, num_actions: int):
        super().__init__()
        self.convs = nn.ModuleList([nn.Conv2d(channels, 16, 8, 4), nn.Conv2d(16, 32, 4, 2), nn.Conv2d(32, 32, 3, 1)])
        self.norms = nn.ModuleList([nn.LayerNorm(16), nn.LayerNorm(32), nn.LayerNorm(32)])
        self.hidden, self.hidden_norm = nn.Linear(32 * 6 * 6, 256), nn.LayerNorm(256)
        self.q = nn.Linear(256, num_actions)

    def forward(self, obs: torch.Tensor) -> torch.Tensor:  # (B, H, W, C) uint8
        x = obs.permute(0, 3, 1, 2).float() / 255.0
        for conv, norm in zip(self.convs, self.norms):
            x = torch.relu(norm(conv(x).permute(0, 2, 3, 1)).permute(0, 3, 1, 2))
        x = torch.relu(self.hidden_norm(self.hidden(x.permute(0, 2, 3, 1).flatten(1))))
        return self.q(x)


def lambda_returns(r_t: torch.Tensor, discount_t: torch.Tensor, v_t: torch.Tensor,
                   lambda_t: torch.Tensor) -> torch.Tensor:
    """Peng's Q(lambda) targets backward over a rollout, (T, N) each; the last step bootstraps fully."""
    returns = torch.empty_like(r_t)
    g = v_t[-1]
    for t in reversed(range(r_t.shape[0])):
        lam = lambda_t[t] if t < r_t.shape[0] - 1 else torch.zeros_like(lambda_t[t])
        g = r_t[t] + discount_t[t] * ((1 - lam) * v_t[t] + lam * g)
        returns[t] = g
    return returns


def torch_pqn(seed: int, threshold: float, episodes: int, max_env_steps: int, check_every: int = 5_120) -> dict:
    """One seed of the PyTorch PQN until its greedy success reaches `threshold` or `max_env_steps`."""
    clock = Clock()
    num_envs, steps, minibatches, gamma, lam, lr = 32, 16, 16, 0.97, 0.65, 5e-4
    decay, eps_end = 10_240, 0.02
    torch.manual_seed(seed)
    rng = np.random.default_rng(seed)
    env, params = make(ENV)
    vec = GymnasiumVectorEnv(env, num_envs, params)
    obs, _ = vec.reset(seed=seed)
    network = SmallTorso(obs.shape[-1], int(vec.single_action_space.n))
    optimizer = torch.optim.Adam(network.parameters(), lr=lr)
    num_actions = int(vec.single_action_space.n)
    vec.step(np.zeros(num_envs, np.int64))  # compiles the adapter's step, as SB3's first step does
    obs, _ = vec.reset(seed=seed)
    clock.setup_done()
    curve: list = []

    def act(batch: np.ndarray) -> np.ndarray:
        with torch.no_grad():
            return network(torch.from_numpy(np.array(batch))).argmax(-1).numpy()

    env_steps, next_check = 0, check_every
    while True:
        frames, actions, rewards, terminated, truncated, values, finals = [], [], [], [], [], [], []
        for _ in range(steps):
            epsilon = max(eps_end, 1.0 - (1.0 - eps_end) * env_steps / decay)
            with torch.no_grad():
                q = network(torch.from_numpy(obs))
            greedy = q.argmax(-1).numpy()
            explore = rng.random(num_envs) < epsilon
            action = np.where(explore, rng.integers(num_actions, size=num_envs), greedy)
            next_obs, reward, term, trunc, info = vec.step(action)
            frames.append(obs)
            actions.append(action)
            rewards.append(reward)
            terminated.append(term)
            truncated.append(trunc)
            values.append(q.max(-1).values)
            finals.append(info.get("final_obs"))
            obs = next_obs
            env_steps += num_envs
        with torch.no_grad():
            # The value each step led to: the next step's acting forward, the last step's own forward, or for a
            # truncation the final observation's.
            v_t = torch.stack(values[1:] + [network(torch.from_numpy(obs)).max(-1).values])
            for t, (trunc, final) in enumerate(zip(truncated, finals)):
                if trunc.any():
                    index = np.flatnonzero(trunc)
                    v_t[t, index] = network(torch.from_numpy(np.stack(final[index]))).max(-1).values
        term_t = torch.from_numpy(np.stack(terminated).astype(np.float32))
        trunc_t = torch.from_numpy(np.stack(truncated).astype(np.float32))
        targets = lambda_returns(torch.from_numpy(np.stack(rewards).astype(np.float32)), gamma * (1 - term_t), v_t,
                                 lam * (1 - trunc_t))
        flat_obs = torch.from_numpy(np.concatenate(frames))
        flat_actions = torch.from_numpy(np.concatenate(actions))
        flat_targets = targets.reshape(-1)
        for batch in torch.from_numpy(rng.permutation(steps * num_envs)).reshape(minibatches, -1):
            q = network(flat_obs[batch]).gather(1, flat_actions[batch, None]).squeeze(1)
            loss = nn.functional.huber_loss(q, flat_targets[batch])
            optimizer.zero_grad()
            loss.backward()
            nn.utils.clip_grad_norm_(network.parameters(), 10.0)
            optimizer.step()
        if env_steps >= next_check:
            next_check += check_every
            if _check(clock, curve, env_steps, act, episodes, "torch-pqn", seed) >= threshold \
                    or env_steps >= max_env_steps:
                break
    return _seed_row(seed, curve, threshold)


def _seed_row(seed: int, curve: list, threshold: float) -> dict:
    last = curve[-1]
    reached = last["success"] >= threshold
    return {"seed": seed, "reached": reached, "curve": curve, "setup_s": last["setup_s"],
            "env_steps_to_threshold": last["env_steps"] if reached else None,
            "seconds_to_threshold": round(last["setup_s"] + last["train_s"], 1) if reached else None,
            "seconds_to_threshold_no_compile": last["train_s"] if reached else None,
            "success_at_threshold": last["success"] if reached else None}


# name: (the JAX learner training the same preset, torso, trainer)
LEARNERS = {"torch:sb3-dqn": ("dqn:default", "SB3 CnnPolicy: conv 32-64-64, dense 512", sb3_dqn),
            "torch:pqn": ("pqn:small-torso", "conv 16-32-32, dense 256, LayerNorm", torch_pqn)}
