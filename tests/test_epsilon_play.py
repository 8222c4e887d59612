"""Epsilon-greedy play: a policy's action replaced, with probability epsilon, by a uniform one from the
episode's own step key."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from jaxplan.evaluation import rollouts

ACTIONS = 9


def _constant(action: int) -> rollouts.Policy:
    return lambda keys, obs, states: jnp.full(keys.shape, action, jnp.int32)


def _keys(count: int, seed: int = 0) -> jax.Array:
    return jax.random.split(jax.random.key(seed), count)


def test_epsilon_zero_is_the_policy_and_one_is_uniform():
    keys = _keys(9000)
    np.testing.assert_array_equal(rollouts.epsilon_greedy_policy(_constant(3), 0.0, ACTIONS)(keys, None, None), 3)
    actions = np.asarray(rollouts.epsilon_greedy_policy(_constant(3), 1.0, ACTIONS)(keys, None, None))
    counts = np.bincount(actions, minlength=ACTIONS)
    assert counts.size == ACTIONS  # never an action outside [0, 9)
    # 1,000 expected per action; a binomial's standard deviation is about 30, so 150 is five of them
    assert np.all(np.abs(counts - 1000) < 150), counts


def test_a_share_epsilon_of_the_actions_is_drawn():
    keys = _keys(20000)
    actions = np.asarray(jax.jit(rollouts.epsilon_greedy_policy(_constant(3), 0.25, ACTIONS))(keys, None, None))
    # a uniform draw equals the policy's action one time in nine: 0.25 * 8/9 of the actions differ
    changed = np.mean(actions != 3)
    assert abs(changed - 0.25 * 8 / 9) < 0.015, changed


def test_an_episode_plays_the_same_way_in_any_batch():
    keys = _keys(64)
    act = rollouts.epsilon_greedy_policy(lambda k, obs, s: jnp.argmax(obs, -1).astype(jnp.int32), 0.3, ACTIONS)
    obs = jax.random.normal(jax.random.key(1), (64, ACTIONS))
    whole = np.asarray(act(keys, obs, None))
    np.testing.assert_array_equal(np.asarray(act(keys[10:20], obs[10:20], None)), whole[10:20])
    assert np.any(whole != np.argmax(obs, -1))  # the noise did act somewhere


@pytest.mark.parametrize("epsilon", [-0.1, 1.5])
def test_epsilon_outside_its_range_is_refused(epsilon):
    with pytest.raises(ValueError, match=r"epsilon must be in \[0, 1\]"):
        rollouts.epsilon_greedy_policy(_constant(0), epsilon, ACTIONS)
