"""The ensemble of a run's members: argmax of their mean Q, loaded with every member stacked."""

import flax.linen as nn
import jax
import jax.numpy as jnp
import numpy as np
import pytest

from jaxplan.cli import evaluate
from jaxplan.deploy import methods
from jaxplan.deploy import run_policy as policy
from jaxplan.evaluation import rollouts, suite
from studies.sensing import noise_study


def _members(count: int):
    network = nn.Dense(4)
    obs = jax.random.normal(jax.random.key(1), (64, 5))
    stacked = jax.vmap(network.init, in_axes=(0, None))(jax.random.split(jax.random.key(0), count), obs)
    return network, stacked, obs


@pytest.mark.parametrize("jit", [False, True])
def test_the_ensemble_acts_on_the_members_mean_q(jit):
    network, stacked, obs = _members(3)
    act = rollouts.ensemble_q_policy(network, stacked)
    act = jax.jit(act) if jit else act
    actions = act(None, obs, None)
    q_each = [network.apply(jax.tree.map(lambda x, i=i: x[i], stacked), obs) for i in range(3)]
    expected = np.argmax(np.mean(q_each, axis=0), -1)
    np.testing.assert_array_equal(actions, expected)
    assert actions.dtype == jnp.int32
    # the vote is not any one member's: somewhere it differs from each of them
    for q in q_each:
        assert np.any(np.argmax(q, -1) != expected)


def test_an_ensemble_of_one_is_its_member(finished_run):
    single = methods.learned_method(finished_run)
    ensemble = methods.learned_method(finished_run, policy.ENSEMBLE)
    leaves = zip(jax.tree.leaves(single.policy_params), jax.tree.leaves(ensemble.policy_params))
    for one, stacked in leaves:
        assert stacked.shape == (1, *one.shape)
        np.testing.assert_array_equal(stacked[0], one)
    env, params = suite.make_for(single, "crossing")
    obs = jax.vmap(lambda k: env.reset(k, params)[0])(jax.random.split(jax.random.key(3), 8))
    np.testing.assert_array_equal(ensemble.make_policy(ensemble.policy_params, params)(None, obs, None),
                                  single.make_policy(single.policy_params, params)(None, obs, None))
    assert ensemble.label == single.label  # one member: nothing to tell apart


@pytest.mark.parametrize("seed_index", [1, -1, "all", "mean"])
def test_a_seed_index_the_run_lacks_is_refused(finished_run, seed_index):
    with pytest.raises(ValueError, match="seed index must be in \\[0, 1\\) or 'ensemble'"):
        policy.load(finished_run, seed_index)


def test_the_clis_take_ensemble_as_a_seed_index():
    assert noise_study.build_parser().parse_args(["--seed-index", "ensemble"]).seed_index == policy.ENSEMBLE
    assert evaluate.build_parser().parse_args(["--seed-index", "ensemble"]).seed_index == policy.ENSEMBLE
