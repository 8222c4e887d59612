"""Named environments: `make(name, **overrides) -> (env, params)`."""

from __future__ import annotations

import dataclasses
from typing import Any

from jaxplan.world import scenarios
from jaxplan.world.environment import Environment
from jaxplan.world.params import STATIC_FIELDS, EnvParams

_REGISTRY: dict[str, tuple[Environment, dict[str, Any]]] = {}


def register(name: str, scenario: scenarios.ScenarioFn, *, parts: dict[str, Any] | None = None,
             **param_defaults: Any) -> None:
    """Add a scenario under `name`, with the EnvParams fields it changes from the defaults.

    `parts` replaces other Environment fields (reward, sensor, obstacle_motion, a mixture's components).
    """
    params = EnvParams(**param_defaults)  # fail now, not at make()
    env = Environment(scenario=scenario, default_params=params, name=name, **(parts or {}))
    _REGISTRY[name] = (env, param_defaults)


def registered() -> tuple[str, ...]:
    """Names `make` accepts."""
    return tuple(_REGISTRY)


def make(name: str, **overrides: Any) -> tuple[Environment, EnvParams]:
    """The environment called `name` and its params, with EnvParams fields overridden.

    Raises ValueError for an unknown name, an unknown field or a value out of range. gymnax's
    environments by `gymnax:<id>` come through `jaxplan.make` (`jaxplan.compat.by_name`).
    """
    if name not in _REGISTRY:
        raise ValueError(f"unknown environment {name!r}; registered: {', '.join(_REGISTRY)}")
    env, defaults = _REGISTRY[name]
    fields = EnvParams.__dataclass_fields__
    unknown = sorted(set(overrides) - set(fields))
    if unknown:
        raise ValueError(f"unknown EnvParams field(s) {unknown}; see help(jaxplan.EnvParams)")
    params = EnvParams(**{**defaults, **overrides})
    return dataclasses.replace(env, default_params=params), params


register("crossing", scenarios.crossing, num_obstacles=1)
register("head_on_exact", scenarios.head_on_exact, num_obstacles=1, position_noise=0.0)
register("crossing_angle", scenarios.crossing_angle, num_obstacles=1)
register("overtaking", scenarios.overtaking, num_obstacles=1)
register("circle_crossing", scenarios.circle_crossing, num_obstacles=6)
register("random", scenarios.random_movers, num_obstacles=6)
register("clutter", scenarios.clutter, num_obstacles=6)
register("trap", scenarios.trap, max_obstacles=scenarios.TRAP_DISKS, num_obstacles=scenarios.TRAP_DISKS,
         max_steps=300)


TRAP_COMPONENTS = ("trap", "trap_escape")  # the mixture's components EnvParams.mixture_trap_weight weighs
CROWD_COMPONENTS = ("circle_crossing", "random")  # and those EnvParams.mixture_crowd_weight weighs


def _mixture_of(names: tuple[str, ...]) -> scenarios.ScenarioFn:
    """One training distribution over registered scenarios, each with its registered traced params."""
    components = [(_REGISTRY[name][0].scenario,
                   {k: v for k, v in _REGISTRY[name][1].items() if k not in STATIC_FIELDS and k != "max_steps"})
                  for name in names]
    return scenarios.mixture(components, trap=[name in TRAP_COMPONENTS for name in names],
                             crowd=[name in CROWD_COMPONENTS for name in names])


register("trap_escape", scenarios.trap_escape, max_obstacles=scenarios.TRAP_DISKS, num_obstacles=scenarios.TRAP_DISKS,
         max_steps=300)

# head_on_exact is one fixed episode: evaluated apart (jaxplan.evaluate's head-on grid), so never trained on.
MIXTURE = ("crossing", "crossing_angle", "overtaking", "circle_crossing", "random", "clutter", "trap", "trap_escape")
register("mixture", _mixture_of(MIXTURE), parts={"components": MIXTURE}, max_obstacles=scenarios.TRAP_DISKS,
         max_steps=300)

TRAINING_ONLY = ("trap_escape", "mixture")
DETERMINISTIC = ("head_on_exact",)
"""Scenarios that ignore their key: one episode, reported pass or fail apart from the suite."""


def evaluation_suite() -> tuple[str, ...]:
    """The registered scenarios whose episodes are a distribution, which tuning and comparisons run:
    all but the training aids and the deterministic cases."""
    return tuple(name for name in _REGISTRY if name not in TRAINING_ONLY + DETERMINISTIC)
