"""The learners: DQN (replay and a target network) and PQN (online Q(lambda)), sharing networks and losses.

`make_train(config)` returns the Trainer of `config.algorithm`; both have pure, jittable
`init(key)`, `run(state, first_iteration, num_iterations)` and `train(key)`, and their states
`params` and `updates`, so the CLI, checkpoints and evaluation serve either.
"""

from __future__ import annotations

from typing import Any

from jaxplan.agents import dqn, pqn
from jaxplan.agents.common import seed_keys
from jaxplan.agents.config import TrainConfig
from jaxplan.agents.shards import ONE_BLOCK, Shards

Trainer = dqn.Trainer | pqn.Trainer


def make_train(config: TrainConfig, env: Any = None, env_params: Any = None, shards: Shards = ONE_BLOCK) -> Trainer:
    """The Trainer of `config.algorithm`; `env` (with `env_params`) overrides `config.env`; `shards`
    splits its envs over a mesh axis (`jaxplan.training.distributed`)."""
    factory = {"dqn": dqn.make_train, "pqn": pqn.make_train}[config.algorithm]
    return factory(config, env, env_params, shards)


__all__ = ["Shards", "Trainer", "dqn", "make_train", "pqn", "seed_keys"]
