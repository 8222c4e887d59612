"""Held-out episodes of any policy, run once each to their end, and the metrics of the comparison.

Every episode draws its randomness from its own key only, so episode i of a batch is the
same episode whatever the batch size: a video can re-run exactly the episodes a table counted.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import Any, NamedTuple

import jax
import jax.numpy as jnp
import numpy as np
from flax import struct

from jaxplan.pytree import select
from jaxplan.world import dynamics
from jaxplan.world.environment import Environment, batched_step
from jaxplan.world.geometry import polyline_distance
from jaxplan.world.params import EnvParams
from jaxplan.world.state import EnvState

Policy = Callable[[jax.Array, jax.Array, EnvState], jax.Array]
"""(keys (B,), observations (B, ...), states (B)) -> actions (B,) int32, one key per episode."""



class RecurrentPolicy(NamedTuple):
    """A policy with memory (a tracker, a recurrent network): `init(states) -> carry` for a batch of
    reset states, `step(keys, obs, states, carry) -> (actions, carry)`. `rollout` and `record` take
    either kind."""

    init: Callable[[EnvState], Any]
    step: Callable[[jax.Array, jax.Array, EnvState, Any], tuple[jax.Array, Any]]


def as_recurrent(policy: Policy | RecurrentPolicy) -> RecurrentPolicy:
    """A memoryless policy as a RecurrentPolicy with an empty carry."""
    if isinstance(policy, RecurrentPolicy):
        return policy
    return RecurrentPolicy(init=lambda states: (), step=lambda keys, obs, states, carry: (policy(keys, obs, states),
                                                                                          carry))


Z95 = 1.959964  # the standard normal quantile of a two-sided 95% interval
INTRUSION_DISTANCE = 0.2  # m edge to edge: closer than this counts as an intrusion step


@struct.dataclass
class EpisodeStats:
    """Per-episode outcomes, each (B,)."""

    success: jax.Array  # bool
    collision: jax.Array  # bool
    timeout: jax.Array  # bool
    length: jax.Array  # int32 steps
    episode_return: jax.Array  # float32
    deviation_mean: jax.Array  # m, distance to the reference averaged over the episode's steps
    deviation_rms: jax.Array  # m, root mean square of the same
    deviation_max: jax.Array  # m
    path_length: jax.Array  # m travelled by the robot
    reference_length: jax.Array  # m, length of the reference polyline
    min_clearance: jax.Array  # m edge to edge over the episode; inf without obstacles
    intrusion_steps: jax.Array  # int32, steps ending closer than INTRUSION_DISTANCE to an obstacle


@struct.dataclass
class Trajectory:
    """What `record` keeps of each step, time-major: (T + 1, B, ...), index 0 the reset state."""

    robot_pos: jax.Array
    obstacle_pos: jax.Array
    obstacle_active: jax.Array
    live: jax.Array  # (T + 1, B) bool, the episode had not ended before this state
    obstacle_radius: jax.Array  # (B, N), constant over an episode
    path: jax.Array  # (B, K, 2) reference polyline
    goal: jax.Array  # (B, 2)
    success: jax.Array  # (B,) bool, reached the goal within the recorded steps
    collision: jax.Array  # (B,) bool


def _episode_keys(key: jax.Array, episodes: int) -> tuple[jax.Array, jax.Array]:
    keys = jax.vmap(jax.random.fold_in, in_axes=(None, 0))(key, jnp.arange(episodes))  # episode i's key
    pairs = jax.vmap(jax.random.split)(keys)
    return pairs[:, 0], pairs[:, 1]


def _reset(env: Environment, params: EnvParams, key: jax.Array, episodes: int):
    reset_keys, run_keys = _episode_keys(key, episodes)
    return jax.vmap(env.reset_env, in_axes=(0, None))(reset_keys, params), run_keys


def _advance(env: Environment, params: EnvParams, policy: RecurrentPolicy, states: EnvState, carry: Any,
             run_keys: jax.Array, t: jax.Array):
    """One step of every episode: the stepped states, the rewards and the policy's carry."""
    step_keys = jax.vmap(lambda k: jax.random.split(jax.random.fold_in(k, t)))(run_keys)
    obs = jax.vmap(env.observe, in_axes=(0, None))(states, params)
    actions, carry = policy.step(step_keys[:, 0], obs, states, carry)  # ignoring obs costs no render under jit
    stepped = jax.vmap(env.step_env, in_axes=(0, 0, 0, None))(step_keys[:, 1], states, actions, params)
    reward = jax.vmap(env.reward, in_axes=(0, 0, 0, None))(states, actions, stepped, params)
    return stepped, reward, carry


def rollout(env: Environment, params: EnvParams, policy: Policy | RecurrentPolicy, key: jax.Array,
            episodes: int) -> EpisodeStats:
    """Run `episodes` episodes side by side to their end (no auto-reset); jittable."""
    policy = as_recurrent(policy)
    states, run_keys = _reset(env, params, key, episodes)
    zeros, counts = jnp.zeros(episodes), jnp.zeros(episodes, jnp.int32)
    path_step = jnp.linalg.norm(jnp.diff(states.path, axis=1), axis=-1)
    stats = EpisodeStats(success=zeros > 0, collision=zeros > 0, timeout=zeros > 0, length=counts,
                         episode_return=zeros, deviation_mean=zeros, deviation_rms=zeros, deviation_max=zeros,
                         path_length=zeros, reference_length=path_step.sum(-1),
                         min_clearance=jnp.full(episodes, jnp.inf), intrusion_steps=counts)

    def running(carry):
        _, _, stats, t = carry
        return (t < params.max_steps) & ~jnp.all(stats.success | stats.collision | stats.timeout)

    def body(carry):
        states, memory, stats, t = carry
        live = ~(stats.success | stats.collision | stats.timeout)
        stepped, reward, memory = _advance(env, params, policy, states, memory, run_keys, t)
        deviation = jax.vmap(polyline_distance)(stepped.robot_pos, stepped.path)
        clearance = jax.vmap(dynamics.clearance, in_axes=(0, None))(stepped, params)
        _, timeout = env.episode_end(stepped, params)
        moved = jnp.linalg.norm(stepped.robot_pos - states.robot_pos, axis=-1)
        add = lambda total, value: total + jnp.where(live, value, 0)  # noqa: E731
        stats = stats.replace(
            success=stats.success | (live & stepped.reached_goal),
            collision=stats.collision | (live & stepped.collided),
            timeout=stats.timeout | (live & timeout),
            length=add(stats.length, 1),
            episode_return=add(stats.episode_return, reward),
            deviation_mean=add(stats.deviation_mean, deviation),
            deviation_rms=add(stats.deviation_rms, deviation**2),
            deviation_max=jnp.where(live, jnp.maximum(stats.deviation_max, deviation), stats.deviation_max),
            path_length=add(stats.path_length, moved),
            min_clearance=jnp.where(live, jnp.minimum(stats.min_clearance, clearance), stats.min_clearance),
            intrusion_steps=add(stats.intrusion_steps, (clearance < INTRUSION_DISTANCE).astype(jnp.int32)))
        return select(live, stepped, states), memory, stats, t + 1

    _, _, stats, _ = jax.lax.while_loop(running, body, (states, policy.init(states), stats, jnp.int32(0)))
    steps = jnp.maximum(stats.length, 1).astype(jnp.float32)
    return stats.replace(deviation_mean=stats.deviation_mean / steps,
                         deviation_rms=jnp.sqrt(stats.deviation_rms / steps))


def record(env: Environment, params: EnvParams, policy: Policy | RecurrentPolicy, key: jax.Array, episodes: int,
           steps: int) -> Trajectory:
    """The first `episodes` episodes of `rollout(..., key, n)` (any n >= episodes), step by step.

    Runs exactly `steps` steps; states after an episode's end repeat its last state with
    live False. Jittable, with `episodes` and `steps` static.
    """
    policy = as_recurrent(policy)
    states, run_keys = _reset(env, params, key, episodes)

    def body(carry, t):
        states, memory, live = carry
        stepped, _, memory = _advance(env, params, policy, states, memory, run_keys, t)
        terminated, truncated = env.episode_end(stepped, params)
        states = select(live, stepped, states)
        # `live` going in: the state this step makes is part of the episode (its last one included).
        return (states, memory, live & ~(terminated | truncated)), (states.robot_pos, states.obstacle_pos,
                                                                   states.obstacle_active, live)

    live0 = jnp.ones(episodes, bool)
    (last, _, _), (robot, obstacles, active, live) = jax.lax.scan(body, (states, policy.init(states), live0),
                                                                  jnp.arange(steps))
    first = lambda x0, xs: jnp.concatenate([x0[None], xs])  # noqa: E731
    # After its end an episode's state stays its last one, whose flags are its outcome.
    return Trajectory(robot_pos=first(states.robot_pos, robot), obstacle_pos=first(states.obstacle_pos, obstacles),
                      obstacle_active=first(states.obstacle_active, active), live=first(live0, live),
                      obstacle_radius=states.obstacle_radius, path=states.path, goal=states.goal,
                      success=last.reached_goal, collision=last.collided)


def wilson_interval(successes: int, trials: int, z: float = Z95) -> tuple[float, float]:
    """The Wilson score interval of a binomial rate (95% by default)."""
    if trials == 0:
        return 0.0, 1.0
    rate = successes / trials
    scale = 1 + z**2 / trials
    centre = (rate + z**2 / (2 * trials)) / scale
    half = z / scale * math.sqrt(rate * (1 - rate) / trials + z**2 / (4 * trials**2))
    return max(0.0, centre - half), min(1.0, centre + half)


def _mean(values: np.ndarray) -> float | None:
    return float(np.mean(values)) if values.size else None


def summarise(stats: EpisodeStats, dt: float) -> dict:
    """Rates with 95% Wilson intervals and the comparison's means, as plain JSON values.

    `dt` is the env's step in seconds (`params.dt`). Deviation figures are per-episode (mean,
    RMS, max over its steps) averaged over episodes;
    time to goal and path-length ratio count successes only (None when there are none);
    clearance figures skip episodes without obstacles.
    """
    s = jax.tree.map(np.asarray, stats)
    n = int(s.success.shape[0])
    out: dict = {"episodes": n}
    for name in ("success", "collision", "timeout"):
        count = int(np.sum(getattr(s, name)))
        out[f"{name}_rate"] = count / n if n else 0.0
        out[f"{name}_ci95"] = [round(v, 4) for v in wilson_interval(count, n)]
    won = s.success
    clearance = s.min_clearance[np.isfinite(s.min_clearance)]
    out.update({
        "mean_return": _mean(s.episode_return),
        "mean_length": _mean(s.length),
        "time_to_goal_s": _mean(s.length[won] * dt),
        "path_length_ratio": _mean(s.path_length[won] / np.maximum(s.reference_length[won], 1e-6)),
        "deviation_mean_m": _mean(s.deviation_mean),
        "deviation_rms_m": _mean(s.deviation_rms),
        "deviation_max_m": _mean(s.deviation_max),
        "clearance_min_mean_m": _mean(clearance),
        "clearance_min_p5_m": float(np.percentile(clearance, 5)) if clearance.size else None,
        "intrusion_ratio": float(np.sum(s.intrusion_steps) / max(int(np.sum(s.length)), 1)),
        # Each episode's end in episode order (S goal, C collision, T timeout): what pairs two methods' outcomes
        # on the same episodes (jaxplan.evaluation.comparison).
        "outcomes": "".join(np.where(s.success, "S", np.where(s.collision, "C", "T")).tolist()),
    })
    return out


def episode_returns(env, params, act: Callable[[jax.Array], jax.Array], key: jax.Array, episodes: int,
                    max_steps: int) -> tuple[jax.Array, jax.Array]:
    """(returns, lengths), each (episodes,), of the first episode of `act` (batched observations to
    actions) in any gymnax-style env, each run from its own key for at most `max_steps` steps. The
    trainer's evaluation for envs that are not the ball world; jittable."""
    reset_keys, run_keys = _episode_keys(key, episodes)
    obs, states = jax.vmap(env.reset, in_axes=(0, None))(reset_keys, params)

    def running(carry):
        *_, live, t = carry
        return (t < max_steps) & jnp.any(live)

    def body(carry):
        obs, states, returns, lengths, live, t = carry
        step_keys = jax.vmap(jax.random.fold_in, in_axes=(0, None))(run_keys, t)
        obs, states, reward, terminated, truncated, _ = batched_step(env)(step_keys, states, act(obs), params)
        returns = returns + jnp.where(live, reward, 0.0)
        lengths = lengths + live.astype(jnp.int32)
        return obs, states, returns, lengths, live & ~(terminated | truncated), t + 1

    carry = (obs, states, jnp.zeros(episodes), jnp.zeros(episodes, jnp.int32), jnp.ones(episodes, bool), 0)
    _, _, returns, lengths, _, _ = jax.lax.while_loop(running, body, carry)
    return returns, lengths


def summarise_returns(returns: jax.Array, lengths: jax.Array) -> dict:
    """Mean return with a 95% normal interval (the episodes differ by their keys), and lengths."""
    returns, lengths = np.asarray(returns, np.float64), np.asarray(lengths)
    n = returns.size
    half = Z95 * returns.std(ddof=1) / math.sqrt(n) if n > 1 else float("inf")
    return {"episodes": n, "mean_return": float(returns.mean()),
            "return_ci95": [float(returns.mean() - half), float(returns.mean() + half)],
            "min_return": float(returns.min()), "max_return": float(returns.max()),
            "mean_length": float(lengths.mean())}


def greedy_q_policy(network, network_params) -> Policy:
    """argmax_a Q(obs, a)."""
    return lambda keys, obs, states: jnp.argmax(network.apply(network_params, obs), -1).astype(jnp.int32)


def epsilon_greedy_policy(policy: Policy, epsilon: float, num_actions: int) -> Policy:
    """Memoryless `policy` with each action replaced, with probability `epsilon`, by one drawn uniformly from
    [0, num_actions): the play of a Q-learner's training (and of the DQN paper's evaluation). The draws come from
    the episode's own step keys, so an episode plays the same way in any batch; `policy` is handed a key split
    from the same step key, so at epsilon 0 a deterministic policy (a greedy Q policy) plays exactly as alone."""
    if not 0.0 <= epsilon <= 1.0:
        raise ValueError(f"epsilon must be in [0, 1], got {epsilon}")
    if num_actions < 1:
        raise ValueError(f"num_actions must be >= 1, got {num_actions}")

    def act(keys, obs, states):
        draws = jax.vmap(lambda key: jax.random.split(key, 3))(keys)  # (B, 3): the coin, the action, the policy's own
        explore = jax.vmap(jax.random.uniform)(draws[:, 0]) < epsilon
        uniform = jax.vmap(lambda key: jax.random.randint(key, (), 0, num_actions))(draws[:, 1])
        return jnp.where(explore, uniform, policy(draws[:, 2], obs, states)).astype(jnp.int32)

    return act


def ensemble_q_policy(network, stacked_params) -> Policy:
    """argmax_a of the members' mean Q(obs, a), `stacked_params` leading with the members' axis: seeds trained
    alike have Q values on one scale (the same rewards and discount), so their mean is a fair vote."""
    def act(keys, obs, states):
        q_members = jax.vmap(network.apply, in_axes=(0, None))(stacked_params, obs)
        return jnp.argmax(q_members.mean(0), -1).astype(jnp.int32)

    return act
