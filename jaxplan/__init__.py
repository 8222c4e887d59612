"""jaxplan: local trajectory planning among moving obstacles with deep Q-learning, in JAX.

The package has rooms: `world` (the ball world), `agents` (DQN and PQN with their networks, losses
and replay), `evaluation` (held-out rollouts, splits, classical planners, tracker, videos) and
`compat` (gymnax and Gymnasium); the command-line programs and a run's infrastructure (config,
checkpoints, loggers, distribution, export) sit on top.

The world (imported with the package):
  make, register, registered     named scenarios -> (Environment, EnvParams)
  Environment, EnvParams, EnvState, new_state, egocentric_image, bouncing_motion, ObstacleMotion
  dynamics, geometry, render, rewards, scenarios, spaces   the world's parts, one idea a module
  sensing                        the detector: noisy, missed, phantom and late obstacle reports

The learners and what surrounds them (imported on first use, so `import jaxplan` stays light):
  TrainConfig, PRESETS           every knob of a run, and the named starting points
  make_train                     config -> Trainer with jittable init / run / train(key)
  make_replay_buffer             the on-device circular replay (init / add / sample)
  QNetwork                       the Q-network (conv torso or MLP)
  planners                       classical baselines: velocity obstacle, dynamic window, fields
  tracking                       the alpha-beta tracker planners read when sensing is noisy
  rollout                        held-out episodes of any policy, to their end
  compat                         Gymnasium and gymnax adapters
  export, policy                 a run's policy as a jax.export program; loading a run's policy

Command-line programs: python -m jaxplan.train | .sweep | .evaluate | .noise_study | .export |
  .greedy_curve | .tune_planners | .tune_trackers | .report
"""

from __future__ import annotations

import importlib
from typing import Any

from jaxplan.world import dynamics, geometry, render, rewards, scenarios, sensing, spaces
from jaxplan.world.dynamics import ObstacleMotion, bouncing_motion
from jaxplan.world.environment import Environment
from jaxplan.world.params import EnvParams
from jaxplan.world.registry import make, register, registered
from jaxplan.world.render import egocentric_image
from jaxplan.world.state import EnvState, new_state

_LAZY = {
    "TrainConfig": ("jaxplan.config", "TrainConfig"),
    "PRESETS": ("jaxplan.config", "PRESETS"),
    "make_train": ("jaxplan.agents", "make_train"),
    "make_replay_buffer": ("jaxplan.agents.replay", "make_replay_buffer"),
    "QNetwork": ("jaxplan.agents.networks", "QNetwork"),
    "rollout": ("jaxplan.evaluation.rollouts", "rollout"),
    "planners": ("jaxplan.evaluation.planners", None),
    "tracking": ("jaxplan.evaluation.tracking", None),
    "compat": ("jaxplan.compat", None),
    "export": ("jaxplan.export", None),
    "policy": ("jaxplan.policy", None),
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
    "bouncing_motion", "compat", "dynamics", "egocentric_image", "evaluation", "export", "geometry", "make",
    "make_replay_buffer", "make_train", "new_state", "planners", "policy", "register", "registered", "render",
    "rewards", "rollout", "scenarios", "sensing", "spaces", "tracking", "world",
]
__version__ = "0.1.0"
