"""Fuzzing the inputs a user types: every value is either accepted and works, or refused with the
documented one-line ValueError naming a field; never another exception, a NaN episode or a hang."""

import dataclasses
import functools
import math
import re

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import jaxplan
from jaxplan.agents import make_train
from jaxplan.agents.config import TrainConfig

FLOAT_FIELDS = [f.name for f in dataclasses.fields(jaxplan.EnvParams)
                if f.metadata.get("pytree_node", True) and isinstance(f.default, float)]
WILD = st.one_of(st.floats(-1e6, 1e6), st.sampled_from([math.nan, math.inf, -math.inf, 0.0, -0.0, 1e-30, 1e30]))
FUZZ = settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
FUZZ_CONFIGS = settings(FUZZ, max_examples=20)  # each accepted config traces a trainer's init


ENV_FIELDS = {f.name for f in dataclasses.fields(jaxplan.EnvParams)}
# Cross-field checks name the field they constrain and what bounds it, some in words: the arena's sides as "the
# arena", the largest obstacle radius as "an obstacle's diameter".
NAMED_AS = {"arena_width": ("arena",), "arena_height": ("arena",), "obstacle_radius_max": ("an obstacle's diameter",)}


def _assert_names(message: str, field: str) -> None:
    """A refusal of `field`'s value: one line naming a real field after "EnvParams.", which is `field` itself or a
    field whose check reads `field` and says so (the message names it)."""
    named = re.match(r"EnvParams\.(\w+) ", message)
    assert "\n" not in message and named and named.group(1) in ENV_FIELDS, message
    assert named.group(1) == field or any(re.search(rf"\b{word}\b", message)
                                         for word in (field, *NAMED_AS.get(field, ()))), (field, message)


@functools.cache
def _step():
    env, _ = jaxplan.make("clutter")
    return env, jax.jit(lambda key, params: env.step(key, env.reset(key, params)[1], jnp.int32(1), params))


@FUZZ
@given(field=st.sampled_from(FLOAT_FIELDS), value=WILD)
def test_env_params_are_refused_by_name_or_step_finitely(field, value):
    env, step = _step()
    base = env.default_params
    try:
        params = base.replace(**{field: value})  # a new EnvParams: validated as it is built
    except ValueError as error:
        _assert_names(str(error), field)
        return
    obs, state, reward, terminated, truncated, info = step(jax.random.key(0), params)
    assert obs.shape == (80, 80, 3) and np.isfinite(float(reward)), (field, value, reward)
    final = info["final_state"]  # the state the step ended in (`state` may be the next episode's start)
    if bool(info["state_error"]):  # broken: ended as a collision, never a success, with the collision reward
        assert bool(terminated) and bool(info["collision"]) and not bool(info["success"]), (field, value)
        assert float(reward) == params.collision_reward, (field, value, reward)
    else:  # not flagged: a world whose every position is a finite number
        assert np.all(np.isfinite(np.asarray(final.robot_pos))), (field, value)
        active = np.asarray(final.obstacle_active)
        assert np.all(np.isfinite(np.asarray(final.obstacle_pos)[active])), (field, value)


INT_FIELDS = ["num_envs", "total_env_steps", "learning_starts", "buffer_size", "batch_size", "n_step",
              "log_every", "checkpoint_every", "eval_episodes", "seed", "num_seeds", "hidden", "rollout_steps",
              "num_minibatches", "num_epochs", "keep_params"]
RATE_FIELDS = ["gamma", "learning_rate", "max_grad_norm", "target_tau", "epsilon_start", "epsilon_end", "lr_decay",
               "params_ema",
               "epsilon_fraction", "q_lambda"]
SMALL = dict(num_envs=4, total_env_steps=64, log_every=32, checkpoint_every=32, learning_starts=16, buffer_size=64,
             batch_size=8, conv_features=(4, 4, 4), hidden=8, eval_episodes=0)


@FUZZ_CONFIGS
@given(data=st.data(), algorithm=st.sampled_from(["dqn", "pqn"]))
def test_train_configs_are_refused_by_name_or_build_a_trainer(data, algorithm):
    field = data.draw(st.sampled_from(INT_FIELDS + RATE_FIELDS))
    value = data.draw(st.integers(-2, 2**40) if field in INT_FIELDS else WILD)
    extra = dict(rollout_steps=4, num_minibatches=2) if algorithm == "pqn" else {}
    try:
        config = TrainConfig(**{**SMALL, **extra, "algorithm": algorithm, field: value})
    except ValueError as error:
        message = str(error)
        assert message.startswith("TrainConfig.") and "\n" not in message, message
        return
    trainer = make_train(config)
    shapes = jax.eval_shape(trainer.init, jax.random.key(0))  # every shape of the run, nothing allocated
    assert jax.tree.leaves(shapes)


@pytest.mark.parametrize("action", [9, -1])
def test_gymnasium_actions_out_of_range_raise(action):
    from jaxplan.compat.gymnasium import GymnasiumEnv

    env = GymnasiumEnv(*jaxplan.make("crossing"))
    env.reset(seed=0)
    with pytest.raises(ValueError, match="actions must be integers"):
        env.step(action)
