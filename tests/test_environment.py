"""The gymnax-style contract: jit, vmap, compile once, auto-reset, every scenario."""

import chex
import jax
import jax.numpy as jnp
import numpy as np
import pytest

import jaxplan
from jaxplan.world import registry


def test_reset_and_step_shapes(crossing, jitted):
    env, params = crossing
    reset, step = jitted
    obs, state = reset(jax.random.key(0), params)
    assert obs.shape == (80, 80, 3) and obs.dtype == jnp.uint8
    assert env.observation_space(params).shape == (80, 80, 3)
    assert env.action_space(params).n == 9
    obs, state, reward, terminated, truncated, info = step(jax.random.key(1), state, jnp.int32(2), params)
    assert reward.dtype == jnp.float32 and terminated.dtype == jnp.bool_ and truncated.dtype == jnp.bool_
    assert set(info) == {"final_state", "success", "collision", "state_error", "distance_to_reference", "clearance",
                         "component"}


def test_jit_and_no_jit_agree(crossing, jitted):
    env, params = crossing
    reset, step = jitted
    key = jax.random.key(3)
    obs, state = env.reset(key, params)
    obs_jit, state_jit = reset(key, params)
    chex.assert_trees_all_close((obs, state), (obs_jit, state_jit))
    for t in range(3):
        key_step = jax.random.fold_in(key, t)
        eager = env.step(key_step, state, jnp.int32(t % 9), params)
        compiled = step(key_step, state_jit, jnp.int32(t % 9), params)
        chex.assert_trees_all_close(eager, compiled, atol=1e-5)
        state, state_jit = eager[1], compiled[1]


def test_vmapped_step_equals_per_env_steps(crossing):
    env, params = crossing
    keys = jax.random.split(jax.random.key(4), 6)
    obs, states = jax.jit(jax.vmap(env.reset, in_axes=(0, None)))(keys, params)
    actions = jnp.arange(6, dtype=jnp.int32)
    batched = jax.jit(jax.vmap(env.step, in_axes=(0, 0, 0, None)))(keys, states, actions, params)
    step = jax.jit(env.step)
    for i in range(6):
        pick = lambda x, i=i: x[i]
        single = step(keys[i], jax.tree.map(pick, states), actions[i], params)
        chex.assert_trees_all_close(jax.tree.map(pick, batched), single, atol=1e-5)


def _steps(step, env, params, num_envs, steps=30):
    """`steps` batched random-action steps from fresh resets: (frames, rewards, terminated, truncated, states,
    final observations) per step."""
    obs, states = jax.vmap(env.reset, in_axes=(0, None))(jax.random.split(jax.random.key(0), num_envs), params)

    def body(carry, key):
        states, _ = carry
        key_act, key_step = jax.random.split(key)
        actions = jax.random.randint(key_act, (num_envs,), 0, params.num_actions)
        obs, states, reward, terminated, truncated, info = step(jax.random.split(key_step, num_envs), states,
                                                               actions, params)
        return (states, obs), (obs, reward, terminated, truncated, states, info["final_observation"])

    return jax.jit(lambda s, o: jax.lax.scan(body, (s, o), jax.random.split(jax.random.key(1), steps))[1])(states, obs)


def test_step_batch_equals_the_vmapped_step():
    """Episodes cut at 5 steps: many end at once (more than one block of resets, a block of two) and some between;
    eight obstacles, so every layer of the sensor draws."""
    import dataclasses

    from jaxplan.world.environment import reset_block

    num_envs = 36
    env, params = jaxplan.make("random", num_obstacles=8, max_obstacles=8)
    env, params = dataclasses.replace(env, final_observation=True), params.replace(max_steps=5)
    vmapped = _steps(jax.vmap(env.step, in_axes=(0, 0, 0, None)), env, params, num_envs)
    batched = _steps(env.step_batch, env, params, num_envs)
    ends = vmapped[2] | vmapped[3]
    assert int(ends.sum()) > 3 * num_envs
    assert int(ends.sum(1).max()) > reset_block(num_envs)
    for same in (0, 2, 3, 5):  # frames, episode ends and final frames to the bit
        np.testing.assert_array_equal(batched[same], vmapped[same])
    # Rewards and states to float rounding: XLA fuses the two programs' float ops differently.
    chex.assert_trees_all_close(batched[1], vmapped[1], atol=1e-5)
    chex.assert_trees_all_close(batched[4], vmapped[4], atol=1e-4)


def test_step_batch_refuses_mismatched_batches(crossing):
    env, params = crossing
    keys = jax.random.split(jax.random.key(0), 4)
    _, states = jax.jit(jax.vmap(env.reset, in_axes=(0, None)))(keys, params)
    with pytest.raises(ValueError, match=r"actions must be one per env, shape \(num_envs,\)"):
        env.step_batch(keys, states, jnp.zeros((4, 1), jnp.int32), params)
    with pytest.raises(ValueError, match="states must hold one row per action"):
        env.step_batch(keys[:3], states, jnp.zeros(3, jnp.int32), params)


def test_step_and_reset_compile_once(crossing):
    env, params = crossing
    counted_reset = jax.jit(chex.assert_max_traces(env.reset, n=1))
    counted_step = jax.jit(chex.assert_max_traces(env.step, n=1))
    obs, state = counted_reset(jax.random.key(0), params)
    for t in range(4):
        obs, state, *_ = counted_step(jax.random.key(t), state, jnp.int32(t), params)
    # Traced params may change without a recompile.
    counted_step(jax.random.key(9), state, jnp.int32(0), params.replace(dt=0.1, robot_speed=0.5))
    counted_reset(jax.random.key(1), params.replace(num_obstacles=0))


def test_vmap_over_params(crossing):
    env, params = crossing
    batch = jax.tree.map(lambda x: jnp.stack([jnp.asarray(x)] * 2), params)
    batch = batch.replace(robot_speed=jnp.array([0.5, 1.0]))
    obs, state = jax.jit(jax.vmap(env.reset))(jax.random.split(jax.random.key(0), 2), batch)
    start = jnp.array(state.robot_pos)
    step = jax.jit(jax.vmap(env.step))
    _, state, *_ = step(jax.random.split(jax.random.key(1), 2), state, jnp.ones(2, jnp.int32), batch)
    np.testing.assert_allclose(state.robot_pos[:, 0] - start[:, 0], [0.1, 0.2], atol=1e-6)


def test_auto_reset_on_truncation_and_collision(crossing, jitted):
    env, params = crossing
    _, step = jitted
    _, state = env.reset(jax.random.key(0), params)
    late = state.replace(time=jnp.int32(params.max_steps - 1))
    obs, after, reward, terminated, truncated, info = step(jax.random.key(5), late, jnp.int32(0), params)
    assert truncated and not terminated
    assert after.time == 0 and info["final_state"].time == params.max_steps
    np.testing.assert_allclose(obs, env.observe(after, params))
    # Park the obstacle on the robot's way: terminated, not truncated, and reset.
    blocked = state.replace(obstacle_pos=jnp.broadcast_to(state.robot_pos + jnp.array([0.3, 0.0]),
                                                          state.obstacle_pos.shape))
    obs, after, reward, terminated, truncated, info = step(jax.random.key(6), blocked, jnp.int32(1), params)
    assert terminated and not truncated and info["collision"] and reward <= -5.0
    assert after.time == 0 and not after.collided


def test_final_observation_option(crossing):
    env, params = crossing
    import dataclasses

    env_final = dataclasses.replace(env, final_observation=True)
    _, state = env_final.reset(jax.random.key(0), params)
    *_, info = jax.jit(env_final.step)(jax.random.key(1), state, jnp.int32(1), params)
    np.testing.assert_array_equal(info["final_observation"], env.observe(info["final_state"], params))


# The mixture's step resets into each of its components with that component's registered params
# (test_scenario_mixture.py checks the draws), so its one program steps them all; each component's
# own reset is compiled standalone by test_placements_never_start_in_collision. Compiling each
# component's stepping program again cost about two minutes of worker time.
@pytest.mark.parametrize("name", [name for name in jaxplan.registered() if name not in registry.MIXTURE])
def test_every_scenario_runs_under_jit(name):
    env, params = jaxplan.make(name)

    @jax.jit
    def rollout(key):
        keys = jax.random.split(key, 16)
        _, states = jax.vmap(env.reset, in_axes=(0, None))(keys, params)

        def body(carry, key):
            states = carry
            key_act, key_step = jax.random.split(key)
            actions = jax.random.randint(key_act, (16,), 0, params.num_actions)
            obs, states, reward, term, trunc, info = jax.vmap(env.step, in_axes=(0, 0, 0, None))(
                jax.random.split(key_step, 16), states, actions, params)
            return states, (reward, obs.max(), info["distance_to_reference"])

        return jax.lax.scan(body, states, jax.random.split(key, 60))[1]

    reward, obs_max, distance = rollout(jax.random.key(0))
    assert np.all(np.isfinite(reward)) and np.all(np.isfinite(distance))
    assert reward.min() >= -6.0 and reward.max() <= 10.0
    assert obs_max.max() == 255


@pytest.mark.parametrize("name", jaxplan.registered())
def test_placements_never_start_in_collision(name, reset_episodes):
    _, params = jaxplan.make(name)
    states = reset_episodes(name)  # 2000 validation episodes
    gap = jnp.linalg.norm(states.obstacle_pos - states.robot_pos[:, None], axis=-1) - states.obstacle_radius
    gap = jnp.where(states.obstacle_active, gap, jnp.inf)
    assert np.all(gap > params.robot_radius), f"{name}: min gap {gap.min()}"
    high = np.array([params.arena_width, params.arena_height])
    assert np.all((states.robot_pos > params.robot_radius) & (states.robot_pos < high - params.robot_radius))
    inside = (states.obstacle_pos >= states.obstacle_radius[..., None] - 1e-5) & (
        states.obstacle_pos <= high - states.obstacle_radius[..., None] + 1e-5)
    assert np.all(inside | ~states.obstacle_active[..., None])
    # The safety net that deactivates obstacles placed onto the robot never fires with defaults.
    expected = {"trap": [19], "trap_escape": [19], "mixture": [1, 6, 19]}.get(name, [params.num_obstacles])
    assert np.all(np.isin(states.obstacle_active.sum(-1), expected))


def test_clutter_keeps_its_band(reset_episodes):
    _, params = jaxplan.make("clutter")
    states = reset_episodes("clutter")
    start, goal = states.path[:, 0], states.path[:, -1]
    static = np.asarray(jnp.all(states.obstacle_vel == 0, -1) & states.obstacle_active)
    offsets = jaxplan.world.geometry.point_segment_distance(states.obstacle_pos, start[:, None], goal[:, None])
    assert np.all(np.asarray(offsets)[static] <= jaxplan.world.scenarios.CLUTTER_BAND + 1e-4)
    assert static.sum(-1).min() == params.num_obstacles - 1


@pytest.mark.parametrize("action", [9, -1, 99, 2.0])
def test_out_of_range_actions_raise_when_concrete(crossing, action):
    env, params = crossing
    _, state = env.reset(jax.random.key(0), params)
    with pytest.raises(ValueError, match=r"action must be an integer in \[0, 8\]"):
        env.step(jax.random.key(1), state, action, params)


def test_a_non_finite_state_ends_the_episode_as_a_flagged_collision(crossing):
    env, params = crossing
    _, state = env.reset(jax.random.key(0), params)
    state = state.replace(robot_pos=jnp.array([jnp.nan, 1.0], jnp.float32))
    for step in (env.step, jax.jit(env.step)):
        _, _, reward, terminated, truncated, info = step(jax.random.key(1), state, jnp.int32(0), params)
        assert bool(terminated) and not bool(info["success"]) and bool(info["collision"]) and bool(info["state_error"])
        assert float(reward) == params.collision_reward
    _, _, _, _, _, info = env.step(jax.random.key(1), env.reset(jax.random.key(0), params)[1], 0, params)
    assert not bool(info["state_error"])
