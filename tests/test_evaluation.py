"""Evaluation metrics against hand-computed trajectories; fixed seeds give fixed results."""

import jax
import jax.numpy as jnp
import numpy as np

import jaxplan
from jaxplan import evaluation


def _constant(action):
    return lambda key, obs, states: jnp.full(obs.shape[0], action, jnp.int32)


def _run(action, episodes=3):
    env, params = jaxplan.make("crossing", num_obstacles=0, position_noise=0.0)
    rollout = jax.jit(lambda key: evaluation.rollout(env, params, _constant(action), key, episodes))
    return rollout(jax.random.key(0))


def test_straight_to_the_goal():
    # Action 2 heads at 45 degrees: along the reference from (1, 1) to (9, 9), 0.2 m a step. The goal
    # (radius 0.4) is 11.31 m away: reached on step 55 (the swept test counts passing within 0.4 m).
    stats = _run(2)
    assert np.all(stats.success) and not np.any(stats.collision | stats.timeout)
    np.testing.assert_array_equal(stats.length, 55)
    np.testing.assert_allclose(stats.mean_deviation, 0.0, atol=1e-5)
    assert np.all(np.isinf(stats.min_clearance))  # no obstacles


def test_into_the_wall():
    # Action 5 heads to -x: x = 0.8, 0.6, 0.4, 0.2 -> the 0.3 m disk touches x = 0 on step 4. Distances to
    # the reference (its start point is nearest) are 0.2 .. 0.8 m, a mean of 0.5 m.
    stats = _run(5)
    assert np.all(stats.collision) and not np.any(stats.success)
    np.testing.assert_array_equal(stats.length, 4)
    np.testing.assert_allclose(stats.mean_deviation, 0.5, atol=1e-5)
    summary = evaluation.summarise(stats)
    assert summary["collision_rate"] == 1.0 and summary["episodes"] == 3


def test_fixed_seeds_are_deterministic():
    env, params = jaxplan.make("crossing")
    policy = lambda key, obs, states: jax.random.randint(key, obs.shape[:1], 0, 9)  # noqa: E731
    rollout = jax.jit(lambda key: evaluation.rollout(env, params, policy, key, 16))
    first, second = rollout(jax.random.key(5)), rollout(jax.random.key(5))
    for a, b in zip(jax.tree.leaves(first), jax.tree.leaves(second)):
        np.testing.assert_array_equal(a, b)
    assert np.any(first.collision)
