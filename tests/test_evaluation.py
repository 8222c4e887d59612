"""Evaluation metrics against hand-computed trajectories; fixed seeds give fixed results."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import jaxplan
from jaxplan.evaluation import rollouts


def _constant(action):
    return lambda key, obs, states: jnp.full(obs.shape[0], action, jnp.int32)


def _run(action, episodes=3):
    env, params = jaxplan.make("crossing", num_obstacles=0, position_noise=0.0)
    rollout = jax.jit(lambda key: rollouts.rollout(env, params, _constant(action), key, episodes))
    return rollout(jax.random.key(0))


def test_straight_to_the_goal():
    # Action 2 heads at 45 degrees: along the reference from (1, 1) to (9, 9), 0.2 m a step. The goal
    # (radius 0.4) is 11.31 m away: reached on step 55 (the swept test counts passing within 0.4 m).
    stats = _run(2)
    assert np.all(stats.success) and not np.any(stats.collision | stats.timeout)
    np.testing.assert_array_equal(stats.length, 55)
    np.testing.assert_allclose(stats.deviation_mean, 0.0, atol=1e-5)
    assert np.all(np.isinf(stats.min_clearance))  # no obstacles


def test_into_the_wall():
    # Action 5 heads to -x: x = 0.8, 0.6, 0.4, 0.2 -> the 0.3 m disk touches x = 0 on step 4. Distances to
    # the reference (its start point is nearest) are 0.2 .. 0.8 m, a mean of 0.5 m.
    stats = _run(5)
    assert np.all(stats.collision) and not np.any(stats.success)
    np.testing.assert_array_equal(stats.length, 4)
    np.testing.assert_allclose(stats.deviation_mean, 0.5, atol=1e-5)
    summary = rollouts.summarise(stats, dt=0.2)
    assert summary["collision_rate"] == 1.0 and summary["episodes"] == 3


def test_fixed_seeds_are_deterministic():
    env, params = jaxplan.make("crossing")
    policy = lambda keys, obs, states: jax.vmap(lambda k: jax.random.randint(k, (), 0, 9))(keys)  # noqa: E731
    rollout = jax.jit(lambda key: rollouts.rollout(env, params, policy, key, 16))
    first, second = rollout(jax.random.key(5)), rollout(jax.random.key(5))
    for a, b in zip(jax.tree.leaves(first), jax.tree.leaves(second)):
        np.testing.assert_array_equal(a, b)
    assert np.any(first.collision)


def test_known_path_metrics_by_hand():
    straight = rollouts.summarise(_run(2), dt=0.2)
    assert straight["time_to_goal_s"] == pytest.approx(55 * 0.2)
    # 55 steps of 0.2 m = 11.0 m along a reference of 8 * sqrt(2) = 11.314 m.
    assert straight["path_length_ratio"] == pytest.approx(11.0 / (8 * np.sqrt(2)), rel=1e-5)
    assert straight["clearance_min_mean_m"] is None and straight["intrusion_ratio"] == 0.0
    wall = _run(5)
    np.testing.assert_allclose(wall.deviation_rms, np.sqrt((0.2**2 + 0.4**2 + 0.6**2 + 0.8**2) / 4), atol=1e-5)
    np.testing.assert_allclose(wall.deviation_max, 0.8, atol=1e-5)
    summary = rollouts.summarise(wall, dt=0.2)
    assert summary["time_to_goal_s"] is None and summary["path_length_ratio"] is None  # no successes


def test_clearance_and_intrusion_by_hand():
    # A static disk (r 0.5) centred at (3.05, 1); the robot (r 0.3) drives +x from (1, 1) at 0.2 m a step.
    # Edge-to-edge gaps after steps 1..7: 1.05, 0.85, 0.65, 0.45, 0.25, 0.05, -0.15 m: contact during step 7.
    params = jaxplan.EnvParams(num_obstacles=1, position_noise=0.0)

    def scenario(key, params):
        pos = jnp.zeros((8, 2)).at[0].set(jnp.array([3.05, 1.0]))
        return jaxplan.new_state(params, jnp.array([1.0, 1.0]), jnp.array([9.0, 1.0]), pos, jnp.zeros((8, 2)),
                                 jnp.full(8, 0.5), jnp.arange(8) < 1)

    env = jaxplan.Environment(scenario=scenario, default_params=params)
    stats = jax.jit(lambda key: rollouts.rollout(env, params, _constant(1), key, 2))(jax.random.key(0))
    assert np.all(stats.collision)
    np.testing.assert_array_equal(stats.length, 7)
    np.testing.assert_allclose(stats.min_clearance, -0.15, atol=1e-5)  # the gap where the step ends, past contact
    np.testing.assert_array_equal(stats.intrusion_steps, 2)  # steps 6 and 7 end under 0.2 m
    assert rollouts.summarise(stats, dt=0.2)["intrusion_ratio"] == pytest.approx(2 / 7)


def test_wilson_interval_by_hand():
    # n = 100, k = 50: centre 0.5, half-width 1.96 / (1 + 0.0384) * sqrt(0.0025 + 0.0000960) = 0.0961.
    low, high = rollouts.wilson_interval(50, 100)
    assert low == pytest.approx(0.4038, abs=1e-4) and high == pytest.approx(0.5962, abs=1e-4)
    low, high = rollouts.wilson_interval(500, 500)
    assert high == 1.0 and low == pytest.approx(0.99237, abs=1e-4)  # all successes still leave doubt


def test_an_episode_is_the_same_in_any_batch_and_when_recorded():
    env, params = jaxplan.make("crossing")
    policy = lambda keys, obs, states: jax.vmap(lambda k: jax.random.randint(k, (), 0, 9))(keys)  # noqa: E731
    many = jax.jit(lambda key: rollouts.rollout(env, params, policy, key, 12))(jax.random.key(3))
    few = jax.jit(lambda key: rollouts.rollout(env, params, policy, key, 5))(jax.random.key(3))
    for a, b in zip(jax.tree.leaves(few), jax.tree.leaves(many)):
        np.testing.assert_array_equal(a, b[:5])
    trajectory = jax.jit(lambda key: rollouts.record(env, params, policy, key, 5, 40))(jax.random.key(3))
    # A live state per step taken plus the reset state, for episodes that ended within 40 steps.
    live_states = np.asarray(trajectory.live).sum(0)
    ended = np.asarray(few.length) < 40
    np.testing.assert_array_equal(live_states[ended], np.asarray(few.length)[ended] + 1)
    last = np.asarray(trajectory.robot_pos)[-1]
    moved = np.linalg.norm(np.diff(np.asarray(trajectory.robot_pos), axis=0), axis=-1).sum(0)
    np.testing.assert_allclose(moved[ended], np.asarray(few.path_length)[ended], rtol=1e-5)
    assert last.shape == (5, 2)
    np.testing.assert_array_equal(np.asarray(trajectory.success)[ended], np.asarray(few.success)[ended])
