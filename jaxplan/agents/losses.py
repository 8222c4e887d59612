"""TD errors and losses, unbatched as in rlax: vmap them over a batch at the call site."""

from __future__ import annotations

import chex
import jax
import jax.numpy as jnp


def q_learning_td(q_tm1: jax.Array, a_tm1: jax.Array, r_t: jax.Array, discount_t: jax.Array,
                  q_t: jax.Array) -> jax.Array:
    """r_t + discount_t * max_a q_t[a] - q_tm1[a_tm1], the target held fixed (paper eqs. 7-8)."""
    chex.assert_rank([q_tm1, a_tm1, r_t, discount_t, q_t], [1, 0, 0, 0, 1])
    target = jax.lax.stop_gradient(r_t + discount_t * jnp.max(q_t))
    return target - q_tm1[a_tm1]


def double_q_learning_td(q_tm1: jax.Array, a_tm1: jax.Array, r_t: jax.Array, discount_t: jax.Array,
                         q_t_value: jax.Array, q_t_selector: jax.Array) -> jax.Array:
    """Double DQN: the online net picks argmax_a q_t_selector, the target net values it."""
    chex.assert_rank([q_tm1, a_tm1, r_t, discount_t, q_t_value, q_t_selector], [1, 0, 0, 0, 1, 1])
    target = r_t + discount_t * q_t_value[jnp.argmax(q_t_selector)]
    return jax.lax.stop_gradient(target) - q_tm1[a_tm1]


def squared_loss(td_error: jax.Array) -> jax.Array:
    """0.5 * td^2: the paper's loss."""
    return 0.5 * td_error**2


def huber_loss(td_error: jax.Array, delta: float = 1.0) -> jax.Array:
    """Quadratic within delta, linear beyond: gradients stay bounded."""
    magnitude = jnp.abs(td_error)
    quadratic = jnp.minimum(magnitude, delta)
    return 0.5 * quadratic**2 + delta * (magnitude - quadratic)


def n_step_target(r: jax.Array, terminated: jax.Array, done: jax.Array, gamma: float) -> tuple[jax.Array, ...]:
    """Discounted return over a window of n steps that stops at the first episode end.

    Args:
      r: (n,) rewards r_{t+1} .. r_{t+n} of the steps from s_t.
      terminated: (n,) whether each step ended in a terminal state (no bootstrap).
      done: (n,) whether each step ended the episode (terminated or truncated).
      gamma: discount per step.

    Returns:
      (reward, discount, last): the summed discounted reward, the discount to apply to the
      bootstrap value, and the index of the step whose next state to bootstrap from.
    """
    chex.assert_rank([r, terminated, done], 1)
    n = r.shape[0]
    ended_before = jnp.concatenate([jnp.zeros(1, bool), jnp.cumsum(done[:-1]) > 0])
    alive = ~ended_before
    powers = gamma ** jnp.arange(n, dtype=jnp.float32)
    reward = jnp.sum(jnp.where(alive, powers * r, 0.0))
    last = jnp.where(jnp.any(done), jnp.argmax(done), n - 1)
    discount = jnp.where(terminated[last], 0.0, gamma ** (last + 1).astype(jnp.float32))
    return reward, discount, last


def lambda_returns(r_t: jax.Array, discount_t: jax.Array, v_t: jax.Array, lambda_t: jax.Array) -> jax.Array:
    """Peng's Q(lambda) targets over one rollout, computed backward in a scan (PQN's targets).

    G_t = r_t + discount_t * ((1 - lambda_t) * v_t + lambda_t * G_{t+1}), so each step mixes
    bootstrapping from its next state with the return after it.

    Args:
      r_t: (T,) reward of step t.
      discount_t: (T,) gamma, or 0 where step t terminated the episode (nothing to bootstrap).
      v_t: (T,) max_a Q of the state step t led to: the episode's final state where it ended.
      lambda_t: (T,) lambda, or 0 where the return must not run on: at a truncation (the next
        step belongs to another episode). The last step's is taken as 0 whatever it is, since
        the rollout holds no G_T.

    Returns:
      (T,) targets, gradients stopped.
    """
    chex.assert_rank([r_t, discount_t, v_t, lambda_t], 1)
    chex.assert_equal_shape([r_t, discount_t, v_t, lambda_t])

    def backward(g_next, step):
        r, discount, v, lam = step
        g = r + discount * ((1.0 - lam) * v + lam * g_next)
        return g, g

    lambda_t = lambda_t.at[-1].set(0.0)
    _, returns = jax.lax.scan(backward, jnp.zeros_like(r_t[-1]), (r_t, discount_t, v_t, lambda_t), reverse=True)
    return jax.lax.stop_gradient(returns)


def large_margin_loss(q_t: jax.Array, a_star: jax.Array, margin: jax.Array) -> jax.Array:
    """max_a (q_t[a] + margin [a != a_star]) - q_t[a_star]: zero once the taught action's value leads
    every other by `margin` (DQfD's supervised loss, Hester et al. 2018). It teaches the argmax and
    leaves the values' scale to the TD loss."""
    chex.assert_rank([q_t, a_star], [1, 0])
    penalty = margin * (jnp.arange(q_t.shape[0]) != a_star).astype(q_t.dtype)
    return jnp.max(q_t + penalty) - q_t[a_star]
