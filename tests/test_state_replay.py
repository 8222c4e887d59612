"""State replay, the codec every ball-world run uses, against a ledger of what really happened.

The ledger records, outside the codec, each step's observation before it, action, reward, flags
and the observation the step ended in. Sampled n-step windows, after the buffer has wrapped
twice, must decode to exactly those, resets inside windows included; and two probes learn
through state replay to Q values that only correct alignment and truncation bootstrapping reach.
"""

import dataclasses
import functools

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import jaxplan
from jaxplan.agents import dqn, losses
from jaxplan.agents.config import TrainConfig
from jaxplan.world import scenarios

NUM_ENVS, SLOTS, N_STEP, GAMMA = 4, 10, 3, 0.9
ITERATIONS = 33  # 3.3 times the slots per env: the write head has wrapped twice


def _wall_start(key, params):
    """crossing, with the robot 0.15 m from the left edge at a random height: steps toward the edge
    terminate (collision), diagonal ones a step later; max_steps truncates the rest."""
    key_world, key_height = jax.random.split(key)
    state = scenarios.crossing(key_world, params)
    return state.replace(robot_pos=jnp.stack([jnp.float32(0.45), jax.random.uniform(key_height, (), minval=2.0,
                                                                                   maxval=8.0)]))


def _vector_sensor(state, params):
    # Time is in it, so every observation of an episode differs, even standing still.
    return jnp.concatenate([state.robot_pos, state.obstacle_pos[0], state.time[None].astype(jnp.float32)])


SENSORS = {"vector": _vector_sensor, "image": jaxplan.world.render.egocentric_image}


@functools.cache
def _trainer(sensor: str) -> dqn.Trainer:
    params = jaxplan.EnvParams(max_steps=5)
    env = jaxplan.Environment(scenario=_wall_start, sensor=SENSORS[sensor], default_params=params)
    config = TrainConfig(num_envs=NUM_ENVS, buffer_size=NUM_ENVS * SLOTS, batch_size=NUM_ENVS * SLOTS,
                         n_step=N_STEP, gamma=GAMMA, total_env_steps=160, log_every=80, checkpoint_every=80,
                         learning_starts=80, conv_features=(4, 4, 4), hidden=8, eval_episodes=0)
    return dqn.make_train(config, env=env, env_params=params)


def _ledger(trainer: dqn.Trainer):
    """Step random actions ITERATIONS times into the replay; returns its state and the ledger, (T, E, ...)."""
    num_actions = trainer.env.action_space(trainer.env_params).n
    observe = jax.vmap(trainer.env.observe, in_axes=(0, None))

    @jax.jit
    def step(state, key):
        key_act, key_step = jax.random.split(key)
        actions = jax.random.randint(key_act, (NUM_ENVS,), 0, num_actions)
        item, (obs, env_state, reward, terminated, truncated, info) = dqn._env_step(
            trainer, trainer.env_params, state.env_state, state.obs, actions, key_step)
        record = {"obs": state.obs, "action": actions, "reward": reward, "terminated": terminated,
                  "truncated": truncated, "final_obs": observe(info["final_state"], trainer.env_params),
                  "step_key": item["step_key"]}
        return state.replace(env_state=env_state, obs=obs, replay=trainer.buffer.add(state.replay, item)), record

    state = jax.jit(trainer.init)(jax.random.key(0))
    records = []
    for t in range(ITERATIONS):
        state, record = step(state, jax.random.fold_in(jax.random.key(1), t))
        records.append(jax.tree.map(np.asarray, record))
    return state.replay, {k: np.stack([r[k] for r in records]) for k in records[0]}


@pytest.mark.parametrize("sensor", sorted(SENSORS))
def test_windows_decode_to_what_happened(sensor):
    trainer = _trainer(sensor)
    replay, ledger = _ledger(trainer)
    done = ledger["terminated"] | ledger["truncated"]
    assert ledger["terminated"].any() and ledger["truncated"].any(), "both kinds of episode end must occur"

    @jax.jit
    def sample_and_decode(replay, key):
        window = trainer.buffer.sample(replay, key)
        obs_tm1, steps, next_obs = trainer.codec.decode(window, trainer.env_params)
        d = steps["terminated"] | steps["truncated"]
        reward, discount, last = jax.vmap(losses.n_step_target, in_axes=(0, 0, 0, None))(
            steps["reward"], steps["terminated"], d, GAMMA)
        return window["step_key"], obs_tm1, steps, reward, discount, last, next_obs(last)

    index = {tuple(ledger["step_key"][t, e]): (t, e) for t in range(ITERATIONS) for e in range(NUM_ENVS)}
    oldest = ITERATIONS - SLOTS  # the first step still stored
    seen, cases = set(), {"reset_before": 0, "end_inside": 0, "wraps": 0}
    for draw in range(12):
        keys, obs_tm1, steps, reward, discount, last, bootstrap = jax.tree.map(
            np.asarray, sample_and_decode(replay, jax.random.key(100 + draw)))
        for b in range(keys.shape[0]):
            t0, e = index[tuple(keys[b, 0])]
            # A window is N_STEP + 1 consecutive steps of one env, all still stored.
            assert [index[tuple(k)] for k in keys[b]] == [(t0 + k, e) for k in range(N_STEP + 1)]
            assert t0 >= oldest
            seen.add((t0, e))
            t = t0 + 1  # the transition starts at the state before step t
            _assert_same_observation(obs_tm1[b], ledger["obs"][t, e])
            for name in ("action", "reward", "terminated", "truncated"):
                np.testing.assert_array_equal(steps[name][b], ledger[name][t:t + N_STEP, e], err_msg=name)
            # The n-step target by hand from the ledger: stop at the first episode end.
            ends = np.flatnonzero(done[t:t + N_STEP, e])
            m = ends[0] + 1 if ends.size else N_STEP
            expected = sum(GAMMA**k * ledger["reward"][t + k, e] for k in range(m))
            np.testing.assert_allclose(reward[b], expected, rtol=1e-6)
            assert last[b] == m - 1
            expected_discount = 0.0 if ledger["terminated"][t + m - 1, e] else GAMMA**m
            np.testing.assert_allclose(discount[b], expected_discount, rtol=1e-6)
            _assert_same_observation(bootstrap[b], ledger["final_obs"][t + m - 1, e])
            cases["reset_before"] += bool(done[t0, e])
            cases["end_inside"] += bool(ends.size and ends[0] < N_STEP - 1)
            cases["wraps"] += (t0 % SLOTS) + N_STEP >= SLOTS
    # Every valid window was drawn, and the cases an off-by-one would break all occurred.
    assert seen == {(t0, e) for t0 in range(oldest, ITERATIONS - N_STEP) for e in range(NUM_ENVS)}
    assert all(count > 0 for count in cases.values()), cases


def _probe_env(scenario, reward, sensor, **param_overrides):
    params = jaxplan.EnvParams(num_headings=1, max_obstacles=1, num_obstacles=0, **param_overrides)
    return jaxplan.Environment(scenario=scenario, reward=reward, sensor=sensor, default_params=params), params


def _still_robot(key, params):
    return jaxplan.new_state(params, jnp.array([5.0, 5.0]), jnp.array([9.0, 9.0]), jnp.zeros((1, 2)),
                             jnp.zeros((1, 2)), jnp.full(1, 0.3), jnp.zeros(1, bool))


def _left_or_right(key, params):
    """The robot at x = 3 or 7 at random, the goal on it: every step reaches it and ends the episode."""
    robot = jnp.stack([jnp.where(jax.random.bernoulli(key), 7.0, 3.0), jnp.float32(5.0)])
    return jaxplan.new_state(params, robot, robot, jnp.zeros((1, 2)), jnp.zeros((1, 2)), jnp.full(1, 0.3),
                             jnp.zeros(1, bool))


PROBE = TrainConfig(num_envs=4, total_env_steps=3_000, log_every=3_000, checkpoint_every=3_000, learning_starts=100,
                    env_steps_per_update=1, buffer_size=400, batch_size=32, learning_rate=3e-3,
                    target_update_period=50, epsilon_end=1.0, gamma=0.5, double_dqn=False, loss="squared",
                    mlp_features=(32, 32), eval_episodes=0)


def _train(env, params, **overrides):
    trainer = dqn.make_train(dataclasses.replace(PROBE, **overrides), env=env, env_params=params)
    assert trainer.codec.sequence_length == trainer.config.n_step + 1  # state replay, not frames
    state, _ = jax.jit(trainer.train)(jax.random.key(0))
    return lambda obs: np.asarray(trainer.network.apply(state.params, jnp.array(obs, jnp.float32)))


def _assert_same_observation(decoded, recorded):
    """Images to the bit; a float sensor re-run in another program may round its last bit differently
    under the suite's code generation (conftest), so it matches to float32 precision."""
    if decoded.dtype == np.uint8:
        np.testing.assert_array_equal(decoded, recorded)
    else:
        np.testing.assert_allclose(decoded, recorded, rtol=1e-6, atol=1e-6)


def test_probe_truncation_bootstraps_through_state_replay():
    # Reward 1 every step, never terminal, truncated after 3 steps, an observation that cannot tell the
    # time: Q = 1 / (1 - 0.5) = 2 only if truncations bootstrap; treated as terminal, Q would average
    # 1.75, 1.5 and 1 (about 1.42).
    env, params = _probe_env(_still_robot, lambda *_: jnp.float32(1.0), lambda s, p: jnp.zeros(1), max_steps=3)
    q = _train(env, params, n_step=2)
    np.testing.assert_allclose(q([[0.0]]), 2.0, atol=0.1)


def test_probe_actions_and_rewards_line_up_with_their_observations():
    # One step per episode; action 1 pays +1 on the right (x > 5) and -1 on the left, action 0 the
    # reverse. An action, reward or observation shifted by one step would be independent of the
    # others and pull every Q toward 0.
    def reward(prev_state, action, state, params):
        return jnp.where((action == 1) == (prev_state.robot_pos[0] > 5.0), 1.0, -1.0).astype(jnp.float32)

    sensor = lambda state, params: jnp.where(state.robot_pos[:1] > 5.0, 1.0, -1.0).astype(jnp.float32)  # noqa: E731
    env, params = _probe_env(_left_or_right, reward, sensor)
    q = _train(env, params, n_step=3)
    np.testing.assert_allclose(q([[1.0], [-1.0]]), [[-1.0, 1.0], [1.0, -1.0]], atol=0.1)
