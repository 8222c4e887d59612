"""A typical PyTorch DQN (Stable-Baselines3 style) on the NumPy ball world, for timing only.

One environment, a NumPy replay of observation and next-observation frames, the same
Nature network and batch, Adam, one update every 4 env steps, a periodic target copy:
the loop a PyTorch user would write. Rewards are simplified (collision only); the
timing is what counts here.
"""

from __future__ import annotations

import jax
import numpy as np
import torch
from numpy_world import NumpyWorld
from timing import REPEATS, median_seconds
from torch import nn

import jaxplan


def nature_network(num_actions: int) -> nn.Module:
    return nn.Sequential(
        nn.Conv2d(3, 32, 8, 4), nn.ReLU(), nn.Conv2d(32, 64, 4, 2), nn.ReLU(), nn.Conv2d(64, 64, 3, 1), nn.ReLU(),
        nn.Flatten(), nn.Linear(64 * 6 * 6, 512), nn.ReLU(), nn.Linear(512, num_actions))


def benchmark(steps: int = 800, repeats: int = REPEATS, batch_size: int = 32, buffer_size: int = 20_000,
              train_every: int = 4) -> dict:
    """Env steps/s: a 200-step warm-up, then `repeats` timed runs of `steps` env steps, the median."""
    env, params = jaxplan.make("crossing")
    pool = jax.vmap(env.reset_env, in_axes=(0, None))(jax.random.split(jax.random.key(0), 256), params)
    pick = lambda i: jax.tree.map(lambda x: np.asarray(x[i % 256])[None], pool)  # noqa: E731
    world = NumpyWorld(pick(0), params)
    obs = world.render()[0]
    q_net, target = nature_network(params.num_actions), nature_network(params.num_actions)
    target.load_state_dict(q_net.state_dict())
    optimizer = torch.optim.Adam(q_net.parameters(), lr=1e-4)
    shape = obs.shape
    observations = np.zeros((buffer_size, *shape), np.uint8)
    next_observations = np.zeros((buffer_size, *shape), np.uint8)
    actions = np.zeros(buffer_size, np.int64)
    rewards = np.zeros(buffer_size, np.float32)
    dones = np.zeros(buffer_size, np.float32)
    rng = np.random.default_rng(0)
    to_tensor = lambda frames: torch.from_numpy(frames).permute(0, 3, 1, 2).float() / 255.0  # noqa: E731
    episode = 0

    def run(first: int, count: int) -> None:
        nonlocal obs, world, episode
        for t in range(first, first + count):
            if rng.random() < 0.1:
                action = int(rng.integers(params.num_actions))
            else:
                with torch.no_grad():
                    action = int(q_net(to_tensor(obs[None])).argmax())
            next_obs, collided = world.step(np.array([action]))
            done = bool(collided[0]) or int(world.time[0]) >= params.max_steps
            slot = t % buffer_size
            observations[slot], next_observations[slot] = obs, next_obs[0]
            actions[slot], rewards[slot], dones[slot] = action, -6.0 * float(collided[0]), float(done)
            obs = next_obs[0]
            if done:
                episode += 1
                world = NumpyWorld(pick(episode), params)
                obs = world.render()[0]
            if t % train_every == 0 and t >= batch_size:
                index = rng.integers(0, min(t + 1, buffer_size), batch_size)
                with torch.no_grad():
                    next_q = target(to_tensor(next_observations[index])).max(1).values
                    target_q = torch.from_numpy(rewards[index]) + 0.99 * (1 - torch.from_numpy(dones[index])) * next_q
                q = q_net(to_tensor(observations[index])).gather(1, torch.from_numpy(actions[index])[:, None])[:, 0]
                loss = nn.functional.smooth_l1_loss(q, target_q)
                optimizer.zero_grad()
                loss.backward()
                nn.utils.clip_grad_norm_(q_net.parameters(), 10.0)
                optimizer.step()
            if t % 1_000 == 0:
                target.load_state_dict(q_net.state_dict())

    run(0, 200)  # warm-up
    done = [200]

    def timed() -> None:
        run(done[0], steps)
        done[0] += steps

    seconds, _ = median_seconds(timed, repeats)
    return {"env_steps_per_s": steps / seconds, "updates_per_s": steps / train_every / seconds,
            "env_steps_timed": steps, "threads": torch.get_num_threads(), "version": torch.__version__}
