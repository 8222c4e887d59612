"""The DQN on probe environments with known Q (frame replay), seeds, and compile-once; state replay has
tests/test_state_replay.py."""

import dataclasses

import chex
import jax
import jax.numpy as jnp
import numpy as np
import pytest
from probes import Probe

import jaxplan
from jaxplan.agents import dqn
from jaxplan.agents.config import TrainConfig

# Off-policy learning from uniform behaviour (epsilon 1) trains every action's Q evenly.
PROBE_CONFIG = TrainConfig(num_envs=4, total_env_steps=3_000, log_every=3_000, checkpoint_every=3_000,
                           learning_starts=100, env_steps_per_update=1, buffer_size=400, batch_size=32,
                           learning_rate=3e-3, target_update_period=50, epsilon_end=1.0, gamma=0.5,
                           double_dqn=False, loss="squared", mlp_features=(32, 32), eval_episodes=0)


def _train_probe(kind, **overrides):
    config = dataclasses.replace(PROBE_CONFIG, **overrides)
    trainer = dqn.make_train(config, env=Probe(kind, num_actions=2))
    state, metrics = jax.jit(trainer.train)(jax.random.key(0))
    return trainer, state


def _q(trainer, state, obs):
    return np.asarray(trainer.network.apply(state.params, jnp.array(obs, jnp.float32)))


@pytest.mark.parametrize("kind, observations, expected", [
    ("constant", [[0.0]], [1.0]),
    ("observed", [[-1.0], [1.0]], [-1.0, 1.0]),
    ("two_step", [[0.0], [1.0]], [0.5, 1.0]),  # gamma 0.5: the reward one step later is worth half
    ("time_limit", [[0.0]], [2.0]),  # truncation bootstraps: 1 + 0.5 + 0.25 + ... = 2
])
def test_probe_q_values(kind, observations, expected):
    trainer, state = _train_probe(kind)
    q = _q(trainer, state, observations)
    np.testing.assert_allclose(q, np.repeat(np.array(expected)[:, None], 2, axis=1), atol=0.08)


def test_bfloat16_compute_still_learns_a_probe():
    # Mixed precision: the torso computes in bfloat16, parameters, Q values and the loss stay float32.
    trainer, state = _train_probe("two_step", compute_dtype="bfloat16")
    assert all(leaf.dtype == jnp.float32 for leaf in jax.tree.leaves(state.params))
    np.testing.assert_allclose(_q(trainer, state, [[0.0], [1.0]]), [[0.5, 0.5], [1.0, 1.0]], atol=0.08)


def test_truncation_is_not_treated_as_termination():
    # The same probe learnt as if truncation ended the value: Q would be 1 + 0.5 + 0.25 at most.
    trainer, state = _train_probe("time_limit", n_step=2, double_dqn=True, loss="huber")
    assert abs(float(_q(trainer, state, [[0.0]]).mean()) - 2.0) < 0.1


SMALL = TrainConfig(num_envs=4, total_env_steps=160, log_every=80, checkpoint_every=80, learning_starts=40,
                    buffer_size=200, batch_size=8, conv_features=(4, 4, 4), hidden=8, eval_episodes=0)


@pytest.fixture(scope="module")
def small_trainer():
    env, params = jaxplan.make("crossing", max_steps=5)
    env = dataclasses.replace(env, final_observation=True)
    return dqn.make_train(SMALL, env=env, env_params=params)


def test_seeds_differ_and_scan_compiles_once(small_trainer):
    trainer = small_trainer
    @chex.assert_max_traces(n=1)
    def chunk(state, first_iteration):
        return trainer.run(state, first_iteration, trainer.config.chunk_iterations)

    run = jax.jit(jax.vmap(chunk, in_axes=(0, None)))
    states = jax.jit(jax.vmap(trainer.init))(jax.random.split(jax.random.key(0), 2))
    kernels = [leaf for leaf in jax.tree.leaves(states.params) if leaf.ndim >= 3]  # biases start at zero
    assert kernels and all(not np.allclose(k[0], k[1]) for k in kernels), "seeds must initialise different networks"
    states, metrics = run(states, jnp.int32(0))
    states, metrics = run(states, jnp.int32(trainer.config.chunk_iterations))  # no retrace
    assert int(states.updates[0]) > 0
    returns = np.asarray(metrics["return_sum"]).sum(-1)
    assert returns[0] != returns[1], "seeds must play different episodes"


def test_the_clis_memory_check_and_the_init_share_one_trace(small_trainer, monkeypatch):
    from jaxplan.agents import seed_keys
    from jaxplan.training import distributed, memory

    trainer = dataclasses.replace(small_trainer)  # a new instance: nothing of it traced yet
    traced = []
    init_state = dqn.init_state
    monkeypatch.setattr(dqn, "init_state", lambda *args: traced.append(1) or init_state(*args))
    mesh = distributed.make_mesh()
    memory.check_memory(trainer, trainer.config, mesh)
    state = distributed.sharded_init(trainer, mesh, np.asarray(jax.random.key_data(seed_keys(trainer.config))))
    assert len(traced) == 1 and int(state.updates[0]) == 0
    assert distributed.member_init(trainer, False) is distributed.member_init(trainer, False)
    assert distributed.member_init(trainer, True) is not distributed.member_init(trainer, False)
