"""TD errors, losses and n-step targets against hand-computed values, with and without jit."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from jaxplan.agents import losses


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


@pytest.mark.parametrize("jit", [False, True])
def test_lambda_returns_by_hand_with_a_termination_and_a_truncation(jit):
    returns = jax.jit(losses.lambda_returns) if jit else losses.lambda_returns
    r_t = jnp.array([1.0, 2.0, 3.0, 4.0])
    v_t = jnp.array([10.0, 20.0, 30.0, 40.0])  # max Q of each step's next (or final) state
    # Step 1 terminates (discount 0), step 2 is truncated (lambda 0); gamma 0.9, lambda 0.5.
    discount_t = jnp.array([0.9, 0.0, 0.9, 0.9])
    lambda_t = jnp.array([0.5, 0.5, 0.0, 0.5])  # the last step's 0.5 is ignored: no G_4 exists
    # G_3 = 4 + 0.9 * 40 = 40                       (the rollout's end bootstraps fully)
    # G_2 = 3 + 0.9 * 30 = 30                       (truncated: the final state's value, no run-on)
    # G_1 = 2                                       (terminal)
    # G_0 = 1 + 0.9 * (0.5 * 10 + 0.5 * G_1) = 6.4
    np.testing.assert_allclose(returns(r_t, discount_t, v_t, lambda_t), [6.4, 2.0, 30.0, 40.0], rtol=1e-6)
    # lambda 0 everywhere is one-step Q-learning's target, r + discount * v.
    np.testing.assert_allclose(returns(r_t, discount_t, v_t, jnp.zeros(4)), r_t + discount_t * v_t, rtol=1e-6)
    # lambda 1 without episode ends is the discounted return bootstrapped at the rollout's end.
    gamma = jnp.full(4, 0.9)
    expected = sum(0.9**k * r for k, r in enumerate([1.0, 2.0, 3.0, 4.0])) + 0.9**4 * 40.0
    assert np.isclose(returns(r_t, gamma, v_t, jnp.ones(4))[0], expected, rtol=1e-6)


def test_lambda_returns_hold_no_gradient():
    grad = jax.grad(lambda v: losses.lambda_returns(jnp.ones(3), jnp.full(3, 0.9), v, jnp.full(3, 0.5)).sum())
    np.testing.assert_array_equal(grad(jnp.ones(3)), np.zeros(3))


@pytest.mark.parametrize("jit", [False, True])
def test_large_margin_loss_by_hand(jit):
    loss = jax.jit(losses.large_margin_loss) if jit else losses.large_margin_loss
    q_t = jnp.array([1.0, 3.0, 2.5])
    # Taught action 2: max(1 + 0.8, 3 + 0.8, 2.5 + 0) - 2.5 = 1.3.
    assert np.isclose(loss(q_t, jnp.int32(2), jnp.float32(0.8)), 1.3)
    # Taught action 1 leads the others by 0.5 < margin 0.8: max(1.8, 3, 3.3) - 3 = 0.3.
    assert np.isclose(loss(q_t, jnp.int32(1), jnp.float32(0.8)), 0.3)
    # A lead of at least the margin costs nothing, and its gradient is zero.
    assert np.isclose(loss(q_t, jnp.int32(1), jnp.float32(0.5)), 0.0)
    grad = jax.grad(losses.large_margin_loss)(q_t, jnp.int32(2), jnp.float32(0.8))
    np.testing.assert_allclose(grad, [0.0, 1.0, -1.0])  # raise the taught action, lower the leading rival
