"""jaxplan with its neighbours: gymnax's own spaces and wrappers, gymnax 0.x's step, Gymnasium's checker."""

import dataclasses

import gymnasium
import gymnax
import jax
import jax.numpy as jnp
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env
from gymnax.wrappers.gym import GymnaxToGymWrapper, GymnaxToVectorGymWrapper
from gymnax.wrappers.purerl import FlattenObservationWrapper, StickyActionWrapper

import jaxplan
from jaxplan.compat import gymnax as gymnax_compat
from jaxplan.compat.gymnasium import GymnasiumEnv, GymnasiumVectorEnv, register_envs
from jaxplan.world import spaces


def test_spaces_are_gymnax_classes_once_gymnax_is_imported_and_ours_behave_alike(crossing):
    env, params = crossing
    assert isinstance(env.action_space(params), gymnax.environments.spaces.Discrete)
    assert isinstance(env.observation_space(params), gymnax.environments.spaces.Box)
    theirs, ours = env.action_space(params), spaces.Discrete(params.num_actions)
    assert (ours.n, ours.shape, ours.dtype) == (theirs.n, theirs.shape, theirs.dtype) == (9, (), jnp.int32)
    draws = jax.vmap(ours.sample)(jax.random.split(jax.random.key(0), 500))
    assert set(np.unique(draws).tolist()) == set(range(9))
    box = spaces.Box(0, 255, (80, 80, 3), jnp.uint8)
    theirs = env.observation_space(params)
    assert (box.low, box.high, box.shape, box.dtype) == (theirs.low, theirs.high, theirs.shape, theirs.dtype)


def test_gymnax_wrappers_run_on_the_ball_world(crossing):
    env, params = crossing
    env = dataclasses.replace(env, final_observation=True)  # what Flatten needs for its final observation
    flat = FlattenObservationWrapper(StickyActionWrapper(env, sticky_action_prob=0.5))
    assert flat.observation_space(params).shape == (80 * 80 * 3,)
    obs, state = jax.jit(flat.reset)(jax.random.key(0), params)  # eagerly, op by op, it takes tens of seconds
    assert obs.shape == (80 * 80 * 3,)
    obs, state, reward, terminated, truncated, info = jax.jit(flat.step)(jax.random.key(1), state, jnp.int32(3),
                                                                         params)
    assert obs.shape == info["final_observation"].shape == (80 * 80 * 3,)
    # Its spaces are what failed (gymnax could not convert foreign ones); its step runs the env eagerly,
    # op by op (seconds), which the vector wrapper below covers jitted.
    # It resets its env in __init__, eagerly unless the reset is jitted (14 s against 4 here); Mutable takes one.
    jitted_reset = gymnax_compat.Mutable(env)
    jitted_reset.reset = jax.jit(env.reset)
    gym_env = GymnaxToGymWrapper(jitted_reset, params, seed=0)
    assert gym_env.action_space == gymnasium.spaces.Discrete(9)
    assert gym_env.observation_space.shape == (80, 80, 3) and gym_env.observation_space.dtype == np.uint8
    vec = GymnaxToVectorGymWrapper(gymnax_compat.Mutable(env), num_envs=2, params=params, seed=0)
    obs, _ = vec.reset(seed=3)
    assert obs.shape == (2, 80, 80, 3)
    assert vec.step(np.array([1, 2]))[0].shape == (2, 80, 80, 3)


def test_legacy_step_merges_the_flags_and_keeps_them(crossing, jitted):
    env, params = crossing
    legacy = gymnax_compat.LegacyStep(env)
    assert legacy.action_space(params).n == 9 and legacy.default_params is env.default_params
    _, state = legacy.reset(jax.random.key(0), params)
    step = jax.jit(legacy.step)
    for t in range(60):  # straight to the goal's side: the episode ends in a collision or at the goal
        obs, state, reward, done, info = step(jax.random.key(t), state, jnp.int32(1), params)
        assert bool(done) == bool(info["terminated"] | info["truncated"])
        if done:
            break
    assert done, "an episode driving one way ends within 60 steps"


def test_gymnasium_env_passes_the_checker_and_ends_on_the_terminal_frame():
    ids = register_envs()
    assert "jaxplan/crossing-v0" in ids and register_envs() == ids
    env = gymnasium.make("jaxplan/crossing-v0", render_mode="rgb_array")
    check_env(env.unwrapped)
    obs, _ = env.reset(seed=5)
    assert obs.flags.writeable and obs.dtype == np.uint8
    for _ in range(300):
        obs, reward, terminated, truncated, info = env.step(1)
        if terminated or truncated:
            break
    assert terminated or truncated
    inner = env.unwrapped
    np.testing.assert_array_equal(obs, np.asarray(inner.env.observe(inner._state, inner.params)))  # not a reset
    assert -6.0 <= reward <= 10.0 and set(info) == {"success", "collision", "state_error", "distance_to_reference",
                                                   "clearance"}
    with pytest.raises(RuntimeError, match=r"the episode has ended \(terminated or truncated\): call reset\(\)"):
        inner.step(1)  # not a step on from the terminal state
    inner.reset(seed=6)
    with pytest.raises(ValueError, match=r"actions must be integers in \[0, 8\]"):
        inner.step(9)


def test_gymnasium_envs_of_one_scenario_compile_once():
    """Eight instances, made as SB3's make_vec_env makes them (each its own `make`, one with other params), share
    one compiled step: the jitted program is the same object and holds one compiled version after all have run."""
    envs = [GymnasiumEnv(*jaxplan.make("crossing")) for _ in range(7)]
    envs.append(GymnasiumEnv(*jaxplan.make("crossing", robot_speed=0.8)))
    for index, env in enumerate(envs):
        env.reset(seed=index)
        env.step(index % 9)
    steps = {id(env._step) for env in envs}
    assert len(steps) == 1 and envs[0]._step._cache_size() == 1
    other = GymnasiumEnv(*jaxplan.make("circle_crossing"))  # another scenario: a program of its own
    assert other._step is not envs[0]._step


def test_vector_env_resets_in_the_step_and_hands_back_the_terminal_frame(crossing):
    env, params = crossing
    vec = GymnasiumVectorEnv(env, 3, params)
    assert vec.metadata["autoreset_mode"] == gymnasium.vector.AutoresetMode.SAME_STEP
    obs, _ = vec.reset(seed=1)
    again, _ = GymnasiumVectorEnv(env, 3, params).reset(seed=1)
    np.testing.assert_array_equal(obs, again)  # seeded
    ended = None
    for _ in range(300):
        before, key = vec._state, vec._key
        obs, reward, terminated, truncated, info = vec.step(np.array([1, 1, 1]))
        if "final_obs" in info:
            ended = (before, key, obs, terminated | truncated, info)
            break
    assert ended is not None
    before, key, obs, done, info = ended
    np.testing.assert_array_equal(info["_final_obs"], done)
    index = int(np.flatnonzero(done)[0])
    # The terminal frame is the render of the state the episode ended in (the same step, redone from its
    # key); the observation beside it is the new episode's first.
    env_key = jax.random.split(jax.random.split(key)[1], 3)[index]
    last = jax.jit(env.transition)(env_key, jax.tree.map(lambda x: x[index], before), jnp.int32(1), params)[0]
    np.testing.assert_array_equal(info["final_obs"][index], np.asarray(jax.jit(env.observe)(last, params)))
    assert not np.array_equal(info["final_obs"][index], obs[index]) and obs.flags.writeable
    assert int(jax.tree.map(lambda x: x[index], vec._state).time) == 0
    with pytest.raises(ValueError, match="shape"):
        vec.step(np.array([1, 1]))


def test_trainer_takes_gymnax_envs_by_name():
    env, params = jaxplan.make("gymnax:CartPole-v1")
    assert env.action_space(params).n == 2
    with pytest.raises(ValueError, match="unknown gymnax env"):
        jaxplan.make("gymnax:NoSuchEnv-v0")


def test_flat_sensor_is_the_state_relative_to_the_robot(crossing, reset_episodes):
    from jaxplan.world import features

    env, params = crossing
    flat = dataclasses.replace(env, sensor=features.relative_state)
    assert flat.observation_space(params).shape == (5 + 5 * params.max_obstacles,)
    state = jax.tree.map(lambda x: x[0], reset_episodes("crossing"))
    obs = np.asarray(flat.observe(state, params))
    scale = 10.0
    np.testing.assert_allclose(obs[:2], (state.goal - state.robot_pos) / scale, rtol=1e-6)
    offsets = obs[5:5 + 2 * params.max_obstacles].reshape(-1, 2)
    active = np.asarray(state.obstacle_active)
    np.testing.assert_allclose(offsets[active], (state.obstacle_pos[active] - state.robot_pos) / scale, rtol=1e-5)
    assert active.sum() == 1 and np.all(offsets[~active] == 0) and np.all(obs[-params.max_obstacles:][~active] == 0)
