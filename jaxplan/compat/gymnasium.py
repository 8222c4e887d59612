"""The ball world as a `gymnasium.Env` and a `gymnasium.vector.VectorEnv`.

Both run the jitted JAX functions and hand back writable NumPy arrays. `GymnasiumEnv` is one
episode at a time: a step that ends the episode returns its terminal frame, and the caller
resets. `GymnasiumVectorEnv` steps a batch of envs in one jitted call and resets the finished
ones in that same step (Gymnasium's `AutoresetMode.SAME_STEP`): the returned observation is the
new episode's, and the terminal frame is in `infos["final_obs"]` (masked by `infos["_final_obs"]`),
rendered from the state the episode ended in.

Instances of one environment share their compiled programs (`compiled`): the params are always passed
as arguments, so `make_vec_env(n_envs=8)` compiles the world once, not eight times.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable
from typing import Any

import gymnasium
import jax
import jax.numpy as jnp
import numpy as np
from gymnasium.vector import AutoresetMode
from gymnasium.vector.utils import batch_space

from jaxplan.world.environment import Environment
from jaxplan.world.params import EnvParams

INFO_KEYS = ("success", "collision", "state_error", "distance_to_reference", "clearance")


def _gymnasium_space(space: Any) -> gymnasium.spaces.Space:
    """Ours (or gymnax's) space as Gymnasium's."""
    if hasattr(space, "n"):
        return gymnasium.spaces.Discrete(int(space.n))
    dtype = np.dtype(space.dtype)
    low, high = (int(space.low), int(space.high)) if np.issubdtype(dtype, np.integer) else (space.low, space.high)
    return gymnasium.spaces.Box(low, high, tuple(space.shape), dtype)


_COMPILED: dict[tuple, dict[str, Callable]] = {}


def compiled(env: Environment, batched: bool) -> dict[str, Callable]:
    """The jitted reset, step and observe of `env` (vmapped over envs when `batched`), made once per environment:
    every field but `default_params` (never read inside, as params are passed) keys the cache, so the instances of
    one scenario, whatever their params, share one compile of each program."""
    key = (batched, *(getattr(env, f.name) for f in dataclasses.fields(env) if f.name != "default_params"))
    if key not in _COMPILED:
        if batched:
            _COMPILED[key] = {"reset": jax.jit(jax.vmap(env.reset, in_axes=(0, None))),
                              "step": jax.jit(env.step_batch),
                              "observe": jax.jit(jax.vmap(env.observe, in_axes=(0, None)))}
        else:
            _COMPILED[key] = {"reset": jax.jit(env.reset_env), "step": jax.jit(env.transition),
                              "observe": jax.jit(env.observe)}
    return _COMPILED[key]


def _check_actions(actions: np.ndarray, num_actions: int) -> np.ndarray:
    """Integer actions in [0, num_actions), or a ValueError that says which are not."""
    actions = np.asarray(actions)
    if not np.issubdtype(actions.dtype, np.integer) or np.any((actions < 0) | (actions >= num_actions)):
        raise ValueError(f"actions must be integers in [0, {num_actions - 1}], got {actions.tolist()}")
    return actions.astype(np.int32)


class GymnasiumEnv(gymnasium.Env):
    """One ball-world env behind Gymnasium's `reset(seed=...)` / `step(action)`.

    Seeding follows Gymnasium: `reset(seed=s)` makes the episodes that follow a function of `s`
    (the JAX key of each episode is drawn from the env's `np_random`). `render()` returns the
    robot's egocentric image, the observation itself.
    """

    metadata = {"render_modes": ["rgb_array"], "render_fps": 5}

    def __init__(self, env: Environment, params: EnvParams | None = None, render_mode: str | None = None):
        if render_mode not in (None, "rgb_array"):
            raise ValueError(f"render_mode must be None or 'rgb_array', got {render_mode!r}")
        self.env, self.params = env, env.default_params if params is None else params
        self.render_mode = render_mode
        self.action_space = _gymnasium_space(env.action_space(self.params))
        self.observation_space = _gymnasium_space(env.observation_space(self.params))
        programs = compiled(env, batched=False)
        self._reset, self._step, self._observe = programs["reset"], programs["step"], programs["observe"]
        self._state = self._key = None
        self._ended = False

    def reset(self, *, seed: int | None = None, options: dict | None = None) -> tuple[np.ndarray, dict]:
        super().reset(seed=seed)
        self._key = jax.random.key(int(self.np_random.integers(2**31 - 1)))
        self._key, reset_key = jax.random.split(self._key)
        self._state = self._reset(reset_key, self.params)
        self._ended = False
        return self._frame(), {}

    def step(self, action: Any) -> tuple[np.ndarray, float, bool, bool, dict]:
        if self._state is None:
            raise RuntimeError("call reset() before step()")
        if self._ended:  # the world would step on from a collision or the goal, as if nothing had ended
            raise RuntimeError("the episode has ended (terminated or truncated): call reset() before step()")
        action = _check_actions(action, self.action_space.n)
        self._key, step_key = jax.random.split(self._key)
        self._state, reward, terminated, truncated, info = self._step(step_key, self._state, jnp.int32(action),
                                                                      self.params)
        self._ended = bool(terminated) or bool(truncated)
        return (self._frame(), float(reward), bool(terminated), bool(truncated),
                {k: np.asarray(info[k]).item() for k in INFO_KEYS})

    def _frame(self) -> np.ndarray:
        return np.array(self._observe(self._state, self.params))  # a writable copy

    def render(self) -> np.ndarray | None:
        return None if self.render_mode is None or self._state is None else self._frame()


class GymnasiumVectorEnv(gymnasium.vector.VectorEnv):
    """`num_envs` ball-world envs stepped together in one jitted, vmapped call, reset in the step
    that ends them (`metadata["autoreset_mode"]` is SAME_STEP; see the module's docstring)."""

    metadata = {"autoreset_mode": AutoresetMode.SAME_STEP, "render_modes": []}

    def __init__(self, env: Environment, num_envs: int, params: EnvParams | None = None):
        if not isinstance(num_envs, int) or num_envs < 1:
            raise ValueError(f"num_envs must be an integer >= 1, got {num_envs!r}")
        self.env, self.params, self.num_envs = env, env.default_params if params is None else params, num_envs
        self.single_action_space = _gymnasium_space(env.action_space(self.params))
        self.single_observation_space = _gymnasium_space(env.observation_space(self.params))
        self.action_space = batch_space(self.single_action_space, num_envs)
        self.observation_space = batch_space(self.single_observation_space, num_envs)
        programs = compiled(env, batched=True)
        self._reset, self._step, self._observe = programs["reset"], programs["step"], programs["observe"]
        self._state = self._key = None

    def reset(self, *, seed: int | list[int] | None = None, options: dict | None = None) -> tuple[np.ndarray, dict]:
        if seed is not None:
            self._key = jax.random.key(seed if isinstance(seed, int) else int(np.random.SeedSequence(seed)
                                                                              .generate_state(1)[0]))
        elif self._key is None:
            self._key = jax.random.key(int(np.random.SeedSequence().generate_state(1)[0]))
        self._key, reset_key = jax.random.split(self._key)
        obs, self._state = self._reset(jax.random.split(reset_key, self.num_envs), self.params)
        return np.array(obs), {}

    def step(self, actions: Any) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, dict]:
        if self._state is None:
            raise RuntimeError("call reset() before step()")
        actions = _check_actions(actions, self.single_action_space.n)
        if actions.shape != (self.num_envs,):
            raise ValueError(f"actions must have shape ({self.num_envs},), got {actions.shape}")
        self._key, step_key = jax.random.split(self._key)
        obs, self._state, reward, terminated, truncated, info = self._step(
            jax.random.split(step_key, self.num_envs), self._state, actions, self.params)
        terminated, truncated = np.array(terminated), np.array(truncated)
        infos: dict[str, Any] = {k: np.array(info[k]) for k in INFO_KEYS}
        done = terminated | truncated
        if done.any():
            final = np.array(self._observe(info["final_state"], self.params))
            infos["final_obs"] = np.full(self.num_envs, None, dtype=object)
            for index in np.flatnonzero(done):
                infos["final_obs"][index] = final[index]
            infos["_final_obs"] = done
        return np.array(obs), np.array(reward), terminated, truncated, infos


def make_env(name: str = "crossing", render_mode: str | None = None, **overrides: Any) -> GymnasiumEnv:
    """`GymnasiumEnv` of a registered scenario with EnvParams `overrides` (the entry point of the
    Gymnasium ids that `register_envs` adds)."""
    from jaxplan.world.registry import make

    env, params = make(name, **overrides)
    return GymnasiumEnv(env, params, render_mode=render_mode)


def make_vector_env(name: str = "crossing", num_envs: int = 16, **overrides: Any) -> GymnasiumVectorEnv:
    """`GymnasiumVectorEnv` of a registered scenario (the vector entry point of the same ids)."""
    from jaxplan.world.registry import make

    env, params = make(name, **overrides)
    return GymnasiumVectorEnv(env, num_envs, params)


def register_envs() -> tuple[str, ...]:
    """Register every jaxplan scenario with Gymnasium as `jaxplan/<name>-v0`, so that
    `gymnasium.make("jaxplan/crossing-v0")` and `gymnasium.make_vec(..., vectorization_mode="vector_entry_point")`
    work; returns the ids. Calling it again changes nothing."""
    from jaxplan.world.registry import registered

    ids = []
    for name in registered():
        env_id = f"jaxplan/{name}-v0"
        if env_id not in gymnasium.registry:
            gymnasium.register(env_id, entry_point=make_env, vector_entry_point=make_vector_env,
                               kwargs={"name": name})
        ids.append(env_id)
    return tuple(ids)
