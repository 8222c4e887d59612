"""TD errors, losses and n-step targets against hand-computed values, with and without jit."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from jaxplan import losses


@pytest.mark.parametrize("jit", [False, True])
def test_q_learning_td_by_hand(jit):
    td = jax.jit(losses.q_learning_td) if jit else losses.q_learning_td
    q_tm1 = jnp.array([1.0, 2.0, 3.0])
    q_t = jnp.array([0.5, 4.0, -1.0])
    # 1.5 + 0.9 * 4 - q_tm1[0] = 5.1 - 1 = 4.1
    assert np.isclose(td(q_tm1, jnp.int32(0), jnp.float32(1.5), jnp.float32(0.9), q_t), 4.1)
    # At a terminal step the discount is 0: target is the reward alone.
    assert np.isclose(td(q_tm1, jnp.int32(2), jnp.float32(1.5), jnp.float32(0.0), q_t), -1.5)


def test_double_q_learning_td_by_hand():
    q_tm1 = jnp.array([1.0, 2.0])
    value = jnp.array([10.0, 20.0])  # target net
    selector = jnp.array([5.0, -5.0])  # online net picks action 0
    assert np.isclose(losses.double_q_learning_td(q_tm1, jnp.int32(1), jnp.float32(0.0), jnp.float32(0.5), value,
                                                  selector), 0.5 * 10.0 - 2.0)


def test_td_gradient_flows_only_through_q_tm1():
    grads = jax.grad(lambda q_tm1, q_t: losses.q_learning_td(q_tm1, jnp.int32(1), jnp.float32(0.0),
                                                             jnp.float32(1.0), q_t), argnums=(0, 1))
    g_tm1, g_t = grads(jnp.array([0.0, 1.0]), jnp.array([3.0, 2.0]))
    np.testing.assert_allclose(g_tm1, [0.0, -1.0])
    np.testing.assert_allclose(g_t, [0.0, 0.0])


def test_losses():
    td = jnp.array([0.5, -3.0])
    np.testing.assert_allclose(losses.squared_loss(td), [0.125, 4.5])
    np.testing.assert_allclose(losses.huber_loss(td), [0.125, 2.5])


def test_n_step_target_stops_at_episode_end():
    gamma = 0.5
    r = jnp.array([1.0, 2.0, 4.0])
    none = jnp.zeros(3, bool)
    reward, discount, last = losses.n_step_target(r, none, none, gamma)
    assert np.isclose(reward, 1 + 0.5 * 2 + 0.25 * 4) and np.isclose(discount, 0.125) and last == 2
    # Terminated at the second step: two rewards, no bootstrap.
    terminated = jnp.array([False, True, False])
    reward, discount, last = losses.n_step_target(r, terminated, terminated, gamma)
    assert np.isclose(reward, 2.0) and discount == 0.0 and last == 1
    # Truncated at the first step: one reward, bootstrap from that step's final state.
    truncated = jnp.array([True, False, False])
    reward, discount, last = losses.n_step_target(r, none, truncated, gamma)
    assert np.isclose(reward, 1.0) and np.isclose(discount, 0.5) and last == 0
