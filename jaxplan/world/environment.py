"""An environment as a frozen bundle of pure functions, with gymnax 1.0's step contract."""

from __future__ import annotations

import dataclasses
from typing import Any

import jax
import jax.numpy as jnp
import numpy as np

from jaxplan.world import dynamics, render, rewards, sensing, spaces
from jaxplan.world.geometry import polyline_distance
from jaxplan.world.params import EnvParams
from jaxplan.world.scenarios import ScenarioFn
from jaxplan.world.state import EnvState


def check_state(state: EnvState, like: EnvState, env_name: str) -> None:
    """ValueError naming the first field whose shape differs from this env's own states (`like`): a state of
    another scenario (a different number of obstacle slots), or a batch of states given to an unbatched step."""
    if not isinstance(state, EnvState):
        raise ValueError(f"state must be an EnvState, got {type(state).__name__}")
    for (path, leaf), want in zip(jax.tree_util.tree_flatten_with_path(state)[0], jax.tree.leaves(like)):
        if jnp.shape(leaf) != jnp.shape(want):
            raise ValueError(f"state.{jax.tree_util.keystr(path).lstrip('.')} has shape {jnp.shape(leaf)}, but the "
                             f"{env_name} env's states have {jnp.shape(want)} (a state of another scenario, or a "
                             "batch given to an unbatched step?)")


def reset_block(num_envs: int) -> int:
    """Envs reset together by `Environment.step_batch`: a sixteenth of the batch (fewer blocks when many end at
    once, little wasted work when one does)."""
    return max(1, num_envs // 16)


def batched_step(env: Any) -> Any:
    """`(keys, states, actions, params) -> env.step's outputs, batched`: `env.step_batch` where the env has one
    (jaxplan's `Environment`), else `jax.vmap(env.step, in_axes=(0, 0, 0, None))` (a gymnax env)."""
    return getattr(env, "step_batch", None) or jax.vmap(env.step, in_axes=(0, 0, 0, None))


@dataclasses.dataclass(frozen=True, eq=False)
class Environment:
    """A ball world made of four replaceable parts, each a plain function.

    Attributes:
      scenario: `(key, params) -> EnvState`, the initial-state generator.
      reward: `(prev_state, action, state, params) -> f32[]`; see `jaxplan.world.rewards.compose`.
      sensor: `(state, params) -> observation`; the default is the egocentric image.
      obstacle_motion: `(key, state, params) -> ObstacleMotion`, a piecewise-linear path per step.
      detector: what the robot perceives (`jaxplan.world.sensing.Detector`); the sensor draws that, while
        collisions, rewards and metrics read the true state. Noise-free unless the params' sensing_* ask.
      default_params: the params `reset` and `step` use when given none.
      final_observation: also render the pre-reset state into info["final_observation"].
        Off by default: it renders twice per step, and info["final_state"] holds the same
        information for a fraction of the cost (render it with `observe` where needed).
      name: for messages and logs.
      components: the names of a mixture's components, in the order of the state's `component` index
        (info["component"]); empty for an env that is not a mixture. Training logs success per component.
    """

    scenario: ScenarioFn
    reward: rewards.RewardFn = rewards.default_reward
    sensor: render.SensorFn = render.egocentric_image
    obstacle_motion: dynamics.MotionFn = dynamics.bouncing_motion
    detector: sensing.Detector = sensing.NOISY_DETECTOR
    default_params: EnvParams = EnvParams()
    final_observation: bool = False
    name: str = "custom"
    components: tuple[str, ...] = ()

    def reset_env(self, key: jax.Array, params: EnvParams) -> EnvState:
        """A fresh state from the scenario generator, sensed."""
        return self.detector.reset(key, self.scenario(key, params), params)

    def reset_for_step(self, key: jax.Array, params: EnvParams) -> EnvState:
        """The state `step(key, ...)` resets to if the episode ends: a pure function of the key,
        so a replay buffer can regenerate it instead of storing it."""
        return self.reset_env(jax.random.split(key)[1], params)

    def step_env(self, key: jax.Array, state: EnvState, action: jax.Array, params: EnvParams) -> EnvState:
        """One transition of the world, without reset, sensed."""
        stepped = dynamics.transition(key, state, action, params, self.obstacle_motion)
        return self.detector.step(key, state, stepped, params)

    def episode_end(self, state: EnvState, params: EnvParams) -> tuple[jax.Array, jax.Array]:
        """(terminated, truncated) for a stepped state: a collision or the goal ends it, the step
        limit cuts it."""
        terminated = state.collided | state.reached_goal
        return terminated, (state.time >= params.max_steps) & ~terminated

    def observe(self, state: EnvState, params: EnvParams | None = None) -> jax.Array:
        """The sensor's reading of a state."""
        return self.sensor(state, self.default_params if params is None else params)

    def reset(self, key: jax.Array, params: EnvParams | None = None) -> tuple[jax.Array, EnvState]:
        """Returns (observation, state)."""
        params = self.default_params if params is None else params
        state = self.reset_env(key, params)
        return self.sensor(state, params), state

    def transition(self, key: jax.Array, state: EnvState, action: jax.Array, params: EnvParams
                   ) -> tuple[EnvState, jax.Array, jax.Array, jax.Array, dict[str, Any]]:
        """One step without reset or sensor: (stepped state, reward, terminated, truncated, info).
        `step` is this plus the auto-reset; a caller that resets itself uses it alone.

        An action outside [0, num_actions) raises ValueError when it is a concrete value. Under jit or
        vmap it cannot raise: there JAX's indexing takes the last action for a too-large index and counts
        a negative one from the end, so a traced caller must keep its actions in range (jaxplan's agents
        and planners produce only in-range actions)."""
        if jnp.ndim(action) != 0:
            raise ValueError(f"action must be one env's action, a scalar, got shape {jnp.shape(action)} (vmap step "
                             "over a batch of envs)")
        if not isinstance(action, jax.core.Tracer):
            value = np.asarray(action)
            if not np.issubdtype(value.dtype, np.integer) or not 0 <= int(value) < params.num_actions:
                raise ValueError(f"action must be an integer in [0, {params.num_actions - 1}], got {action!r}")
        stepped = self.step_env(jax.random.split(key)[0], state, action, params)
        # A non-finite state (a NaN from a custom part or a bad start) ends the episode as a collision, never
        # as a success, with a finite reward, and is flagged: it must not run on as a silent NaN episode.
        # Positions so far out that the reward overflows (a robot at 1e30 m) count as broken too.
        raw_reward = self.reward(state, action, stepped, params)
        broken = ~(jnp.all(jnp.isfinite(stepped.robot_pos)) &
                   jnp.all(jnp.isfinite(stepped.obstacle_pos) | ~stepped.obstacle_active[:, None]) &
                   jnp.isfinite(raw_reward))
        stepped = stepped.replace(collided=stepped.collided | broken, reached_goal=stepped.reached_goal & ~broken)
        reward = jnp.where(broken, jnp.float32(params.collision_reward), raw_reward)
        terminated, truncated = self.episode_end(stepped, params)
        info = {
            "state_error": broken,
            "final_state": stepped,
            "success": stepped.reached_goal,
            "component": stepped.component,
            "collision": stepped.collided,
            "distance_to_reference": polyline_distance(stepped.robot_pos, stepped.path),
            "clearance": dynamics.clearance(stepped, params),
        }
        return stepped, reward, terminated, truncated, info

    def step(
        self, key: jax.Array, state: EnvState, action: jax.Array, params: EnvParams | None = None
    ) -> tuple[jax.Array, EnvState, jax.Array, jax.Array, jax.Array, dict[str, Any]]:
        """Returns (obs, state, reward, terminated, truncated, info), resetting finished episodes.

        On a reset step the observation and state are the new episode's; info["final_state"]
        is the state the old episode ended in, for bootstrapping. The sensor runs once.
        """
        params = self.default_params if params is None else params
        fresh = self.reset_for_step(key, params)
        check_state(state, fresh, self.name)
        stepped, reward, terminated, truncated, info = self.transition(key, state, action, params)
        done = terminated | truncated
        next_state = jax.tree.map(lambda new, old: jnp.where(done, new, old), fresh, stepped)
        if self.final_observation:
            info["final_observation"] = self.sensor(stepped, params)
        return self.sensor(next_state, params), next_state, reward, terminated, truncated, info

    def step_batch(
        self, keys: jax.Array, states: EnvState, actions: jax.Array, params: EnvParams | None = None
    ) -> tuple[jax.Array, EnvState, jax.Array, jax.Array, jax.Array, dict[str, Any]]:
        """`step` over a batch of envs: the values of `jax.vmap(step, in_axes=(0, 0, 0, None))` to the bit.

        Under vmap `step` draws every env's reset state at every step and keeps it where an episode
        ended; here the reset is drawn only for the envs whose episode ended, gathered in blocks of
        `reset_block(num_envs)` envs, as many blocks as there are endings (none at most steps).
        """
        params = self.default_params if params is None else params
        if jnp.ndim(actions) != 1:
            raise ValueError(f"actions must be one per env, shape (num_envs,), got shape {jnp.shape(actions)}")
        num_envs = actions.shape[0]
        rows = {jnp.shape(leaf)[:1] for leaf in jax.tree.leaves(states)}
        if rows != {(num_envs,)}:
            raise ValueError(f"states must hold one row per action ({num_envs} envs), got leading shapes "
                             f"{sorted(rows)}")
        check_state(jax.eval_shape(lambda batch: jax.tree.map(lambda leaf: leaf[0], batch), states),
                    jax.eval_shape(self.reset_for_step, keys[0], params), self.name)
        stepped, reward, terminated, truncated, info = jax.vmap(self.transition, in_axes=(0, 0, 0, None))(
            keys, states, actions, params)
        done = terminated | truncated
        block = reset_block(num_envs)
        # Indices of the ended envs first, then num_envs (out of range: the scatter drops them).
        ended = jnp.nonzero(done, size=num_envs + block, fill_value=num_envs)[0]

        def reset_block_of(index: jax.Array, batch: EnvState) -> EnvState:
            rows = jax.lax.dynamic_slice(ended, (index * block,), (block,))
            fresh = jax.vmap(self.reset_for_step, in_axes=(0, None))(keys[jnp.minimum(rows, num_envs - 1)], params)
            return jax.tree.map(lambda old, new: old.at[rows].set(new, mode="drop"), batch, fresh)

        count = jnp.sum(done.astype(jnp.int32))
        next_state = jax.lax.fori_loop(0, (count + block - 1) // block, reset_block_of, stepped)
        sense = jax.vmap(self.sensor, in_axes=(0, None))
        if self.final_observation:
            info["final_observation"] = sense(stepped, params)
        return sense(next_state, params), next_state, reward, terminated, truncated, info

    def action_space(self, params: EnvParams | None = None) -> Any:
        """The actions' space (gymnax's class once gymnax is imported: `jaxplan.world.spaces`)."""
        params = self.default_params if params is None else params
        return spaces.discrete(params.num_actions)

    def observation_space(self, params: EnvParams | None = None) -> Any:
        """The space of `sensor` outputs, found by tracing it once (no computation)."""
        params = self.default_params if params is None else params
        shape = jax.eval_shape(lambda key: self.reset(key, params)[0], jax.random.key(0))
        high = 255 if jnp.issubdtype(shape.dtype, jnp.integer) else jnp.inf
        low = 0 if jnp.issubdtype(shape.dtype, jnp.integer) else -jnp.inf
        return spaces.box(low, high, shape.shape, shape.dtype)
