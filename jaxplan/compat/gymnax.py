"""gymnax's environments for jaxplan's trainer, and jaxplan's for code written against gymnax 0.x.

- `make("gymnax:CartPole-v1")`: a gymnax environment and its params, which `TrainConfig.env`
  accepts by that name (any id in `gymnax.registered_envs`).
- `LegacyStep(env)`: the five-value step of gymnax 0.x, `(obs, state, reward, done, info)` with
  `done = terminated | truncated` and both flags kept in `info`, which rejax and PureJaxRL
  expect. It needs no gymnax: any env with the six-value step can be wrapped.
"""

from __future__ import annotations

import dataclasses
import math
from typing import Any

import jax

PREFIX = "gymnax:"


def is_gymnax_name(name: str) -> bool:
    return isinstance(name, str) and name.startswith(PREFIX)


def make(name: str, **overrides: Any) -> tuple[Any, Any]:
    """`(env, params)` of the gymnax environment `gymnax:<id>`, with fields of its params overridden;
    ValueError for an unknown id or field, a value that is not a finite number where the field holds one,
    or when gymnax is not installed."""
    env_id = name.removeprefix(PREFIX)
    try:
        import gymnax
    except ImportError as error:
        raise ValueError(f"env {name!r} needs gymnax: pip install 'jaxplan[gymnax]'") from error
    if env_id not in gymnax.registered_envs:
        raise ValueError(f"unknown gymnax env {env_id!r}; gymnax has {', '.join(gymnax.registered_envs)}")
    env, params = gymnax.make(env_id)
    unknown = sorted(set(overrides) - {field.name for field in dataclasses.fields(params)})
    if unknown:
        raise ValueError(f"unknown field(s) {unknown} of {env_id}'s params ({type(params).__name__})")
    for field, value in overrides.items():
        default = getattr(params, field)
        if isinstance(default, bool | int | float) or getattr(default, "ndim", None) == 0:
            if not isinstance(value, bool | int | float) or not math.isfinite(value):
                raise ValueError(f"{env_id}'s params.{field} must be a finite number, got {value!r}")
    return env, params.replace(**overrides)


@dataclasses.dataclass(frozen=True, eq=False)
class LegacyStep:
    """`env` with gymnax 0.x's step; every other attribute is the wrapped env's. Hashable, so
    it can be a static argument of `jax.jit` as gymnax's wrappers make it."""

    env: Any

    def __getattr__(self, name: str) -> Any:
        if name == "env":  # not set yet (during unpickling): no recursion
            raise AttributeError(name)
        return getattr(self.env, name)

    def reset(self, key: jax.Array, params: Any = None) -> tuple[Any, Any]:
        return self.env.reset(key, params)

    def step(self, key: jax.Array, state: Any, action: jax.Array, params: Any = None) -> tuple:
        obs, state, reward, terminated, truncated, info = self.env.step(key, state, action, params)
        return obs, state, reward, terminated | truncated, {**info, "terminated": terminated, "truncated": truncated}


class Mutable:
    """`env` behind a plain object that may be written to. gymnax's `GymnaxToVectorGymWrapper`
    replaces its env's `reset` and `step` with batched versions by assignment, which a frozen
    jaxplan Environment refuses (and which would change it for every other user): give it
    `Mutable(env)`, and the assignments land on this stand-in."""

    def __init__(self, env: Any):
        self._env = env

    def __getattr__(self, name: str) -> Any:
        if name == "_env":
            raise AttributeError(name)
        return getattr(self._env, name)
