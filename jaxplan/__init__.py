"""jaxplan: local trajectory planning among moving obstacles with deep Q-learning, in JAX.

Rooms, each importing only from those above it in this list (tests/test_layering.py checks it):
  world       the ball world: pure functions of (key, state, action, params), scenarios, sensing, tracker
  compat      gymnax environments by name (`jaxplan.make("gymnax:CartPole-v1")`), Gymnasium adapters
  evaluation  rollouts, splits, planners, perception, the comparison suite, grid tuning, member choice, video
  agents      DQN and PQN: TrainConfig and presets, networks, losses, replay
  training    the loop, run folders, checkpoints, metrics, loggers, devices, sweeps
  deploy      a run's policy, pretrained policies, export and the jax-only loader
  cli         `jaxplan train | evaluate | sweep | export | plot`
`provenance` (where a record comes from) and `pytree` (leafwise select) import nothing of jaxplan.

The world (imported with the package):
  make, register, registered     named scenarios -> (Environment, EnvParams); gymnax:<id> too
  Environment, EnvParams, EnvState, new_state, egocentric_image, bouncing_motion, ObstacleMotion
  dynamics, geometry, render, rewards, scenarios, spaces, sensing   the world's parts, one idea a module

The learners and what surrounds them (imported on first use, so `import jaxplan` stays light):
  TrainConfig, PRESETS           every knob of a run, and the named starting points
  make_train                     config -> Trainer with jittable init / run / train(key)
  make_replay_buffer             the on-device circular replay (init / add / sample)
  QNetwork                       the Q-network (conv torso or MLP)
  planners, perception           classical baselines, and the tracker they read when sensing is noisy
  rollout                        held-out episodes of any policy, to their end
  compat, training, deploy       adapters; the training loop; loading, exporting and pretrained policies
"""

from __future__ import annotations

import importlib
from typing import Any

from jaxplan.compat.by_name import make
from jaxplan.world import dynamics, geometry, render, rewards, scenarios, sensing, spaces
from jaxplan.world.dynamics import ObstacleMotion, bouncing_motion
from jaxplan.world.environment import Environment
from jaxplan.world.params import EnvParams
from jaxplan.world.registry import register, registered
from jaxplan.world.render import egocentric_image
from jaxplan.world.state import EnvState, new_state

_LAZY = {
    "TrainConfig": ("jaxplan.agents.config", "TrainConfig"),
    "PRESETS": ("jaxplan.agents.presets", "PRESETS"),
    "make_train": ("jaxplan.agents", "make_train"),
    "make_replay_buffer": ("jaxplan.agents.replay", "make_replay_buffer"),
    "QNetwork": ("jaxplan.agents.networks", "QNetwork"),
    "rollout": ("jaxplan.evaluation.rollouts", "rollout"),
    "planners": ("jaxplan.evaluation.planners", None),
    "perception": ("jaxplan.evaluation.perception", None),
    "compat": ("jaxplan.compat", None),
    "training": ("jaxplan.training", None),
    "deploy": ("jaxplan.deploy", None),
    "agents": ("jaxplan.agents", None),
    "evaluation": ("jaxplan.evaluation", None),
    "world": ("jaxplan.world", None),
}


def __getattr__(name: str) -> Any:
    if name not in _LAZY:
        raise AttributeError(f"module 'jaxplan' has no attribute {name!r}")
    module_name, attribute = _LAZY[name]
    module = importlib.import_module(module_name)
    value = module if attribute is None else getattr(module, attribute)
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(_LAZY))


__all__ = [
    "EnvParams", "EnvState", "Environment", "ObstacleMotion", "PRESETS", "QNetwork", "TrainConfig", "agents",
    "bouncing_motion", "compat", "deploy", "dynamics", "egocentric_image", "evaluation", "geometry", "make",
    "make_replay_buffer", "make_train", "new_state", "perception", "planners", "register", "registered", "render",
    "rewards", "rollout", "scenarios", "sensing", "spaces", "training", "world",
]
__version__ = "0.1.0"
