"""Collisions, goal and rewards against hand-computed values; the swept test never misses."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from jaxplan import EnvParams, new_state
from jaxplan.world import dynamics, rewards

PARAMS = EnvParams(max_obstacles=1, dt=1.0, robot_speed=1.0, obstacle_speed_max=1.0)
RIGHT = jnp.int32(1)  # heading 0: +x
STOP = jnp.int32(0)


def world(robot, obstacle, obstacle_vel=(0.0, 0.0), radius=0.5, goal=(9.0, 9.0), params=PARAMS, active=True):
    return new_state(params, jnp.array(robot), jnp.array(goal), jnp.array([obstacle]), jnp.array([obstacle_vel]),
                     jnp.array([radius]), jnp.array([active]))


step = jax.jit(dynamics.transition, static_argnums=4)


def test_actions_are_stop_then_headings():
    velocities = np.asarray(dynamics.action_directions(EnvParams(action_speed_fractions=(0.5, 1.0))))
    np.testing.assert_allclose(velocities[0], [0, 0])
    np.testing.assert_allclose(velocities[1], [0.5, 0], atol=1e-7)
    np.testing.assert_allclose(velocities[3], [0, 0.5], atol=1e-7)
    np.testing.assert_allclose(velocities[9], [1, 0], atol=1e-7)
    assert velocities.shape == (17, 2)


def test_static_obstacle_ahead_not_reached():
    # Robot 0.3 m moves 5 -> 6; disk r 0.5 at x = 7: 1.0 m apart > 0.8 m.
    state = step(jax.random.key(0), world((5.0, 5.0), (7.0, 5.0)), RIGHT, PARAMS)
    np.testing.assert_allclose(state.robot_pos, [6.0, 5.0])
    assert not state.collided


def test_oncoming_obstacle_hits():
    # The disk moves 7 -> 6 while the robot moves 5 -> 6: they meet mid-step.
    state = step(jax.random.key(0), world((5.0, 5.0), (7.0, 5.0), (-1.0, 0.0)), RIGHT, PARAMS)
    assert state.collided
    np.testing.assert_allclose(state.obstacle_pos, [[6.0, 5.0]])
    np.testing.assert_allclose(state.obstacle_prev_pos, [[7.0, 5.0]])


def test_no_tunnelling_through_a_thin_obstacle():
    # 6 m in one step straight through a static disk: both end frames are clear.
    fast = PARAMS.replace(robot_speed=6.0)
    state = step(jax.random.key(0), world((2.0, 5.0), (5.0, 5.0), radius=0.1, params=fast), RIGHT, fast)
    assert state.collided
    missed = step(jax.random.key(0), world((2.0, 5.0), (5.0, 5.45), radius=0.1, params=fast), RIGHT, fast)
    assert not missed.collided  # 0.45 m off the line > 0.3 + 0.1


def test_inactive_obstacles_never_collide():
    state = step(jax.random.key(0), world((5.0, 5.0), (5.5, 5.0), active=False), STOP, PARAMS)
    assert not state.collided


def test_bounce_reflects_and_still_collides():
    # Disk r 0.5 at x = 9.2 heading +x at 1 m/s: the wall bounce at x = 9.5 sends it back to 8.7.
    params = PARAMS
    state = step(jax.random.key(0), world((5.0, 5.0), (9.2, 5.0), (1.0, 0.0)), STOP, params)
    np.testing.assert_allclose(state.obstacle_pos, [[8.8, 5.0]], atol=1e-6)
    np.testing.assert_allclose(state.obstacle_vel, [[-1.0, 0.0]])
    # A robot waiting at x = 8.1 (1.1 m off, moving away at first) is hit only after the bounce.
    hit = step(jax.random.key(0), world((8.1, 5.0), (9.2, 5.0), (1.0, 0.0)), STOP, params)
    assert hit.collided


def test_wall_touch_is_a_collision():
    state = step(jax.random.key(0), world((9.0, 5.0), (1.0, 1.0)), RIGHT, PARAMS)  # ends at x = 10
    assert state.collided


def test_goal_reached_within_radius_even_when_passed_through():
    fast = PARAMS.replace(robot_speed=4.0)
    state = step(jax.random.key(0), world((3.0, 5.0), (1.0, 1.0), goal=(5.0, 5.1), params=fast), RIGHT, fast)
    assert state.reached_goal and not state.collided


def test_rewards_hand_computed():
    params = EnvParams(max_obstacles=1, dt=0.5)
    prev = world((1.0, 1.0), (8.0, 2.0), goal=(5.0, 1.0), params=params)
    # Path is y = 1; moving to (2, 2) gains 4 - sqrt(10) m and sits 1 m off the path.
    state = prev.replace(robot_pos=jnp.array([2.0, 2.0]))
    gained = 4.0 - np.sqrt(10.0)
    assert np.isclose(rewards.progress(prev, STOP, state, params), gained)
    assert np.isclose(rewards.deviation(prev, STOP, state, params), -0.5 * 1.0 * 0.5)
    assert np.isclose(rewards.time_cost(prev, STOP, state, params), -0.1 * 0.5)
    total = rewards.default_reward(prev, STOP, state, params)
    assert np.isclose(total, gained - 0.25 - 0.05, atol=1e-6)
    crashed = state.replace(collided=jnp.array(True))
    assert np.isclose(rewards.default_reward(prev, STOP, crashed, params), -6.0 + gained - 0.3, atol=1e-6)
    # Crashing while moving away from the goal would be below -6: clipped to the floor.
    backwards = crashed.replace(robot_pos=jnp.array([0.5, 0.5]))
    assert np.isclose(rewards.default_reward(prev, STOP, backwards, params), -6.0)
    arrived = state.replace(reached_goal=jnp.array(True))
    assert np.isclose(rewards.default_reward(prev, STOP, arrived, params), 10.0)  # 10.54 clipped to the ceiling


def test_proximity_charges_close_passes_by_the_metre_and_is_off_by_default():
    params = EnvParams(max_obstacles=1, dt=0.5, proximity_weight=2.0, proximity_distance=0.5)
    # Edges 1.0 - 0.5 - 0.3 = 0.2 m apart: 0.3 m inside the 0.5 m band, for 0.5 s at 2 per m per s.
    near = world((5.0, 5.0), (6.0, 5.0), params=params)
    np.testing.assert_allclose(rewards.proximity(near, STOP, near, params), -2.0 * 0.3 * 0.5, rtol=1e-5)
    far = world((5.0, 5.0), (6.5, 5.0), params=params)  # 0.7 m apart: outside the band
    assert rewards.proximity(far, STOP, far, params) == 0.0
    touching = world((5.0, 5.0), (5.5, 5.0), params=params)  # overlapping: capped at the whole band
    np.testing.assert_allclose(rewards.proximity(touching, STOP, touching, params), -2.0 * 0.5 * 0.5, rtol=1e-5)
    inactive = world((5.0, 5.0), (6.0, 5.0), params=params, active=False)
    assert rewards.proximity(inactive, STOP, inactive, params) == 0.0
    assert rewards.proximity(near, STOP, near, EnvParams(max_obstacles=1)) == 0.0  # weight 0 by default
    with pytest.raises(ValueError, match="proximity_weight"):
        EnvParams(proximity_weight=-1.0)


def test_compose_clips_to_params_range():
    params = EnvParams(reward_max=1.0)
    big = rewards.compose(lambda *args: jnp.float32(5.0))
    state = world((1.0, 1.0), (8.0, 2.0))
    assert big(state, STOP, state, params) == 1.0
    with pytest.raises(ValueError, match="at least one"):
        rewards.compose()


def _reference_closest(robot, robot_vel, obstacle, obstacle_vel, radius, dt, samples=4001):
    """Dense sampling with an exact triangle-wave bounce (any number of bounces)."""
    times = np.linspace(0.0, dt, samples)[:, None]
    low, high = radius, np.array([PARAMS.arena_width, PARAMS.arena_height]) - radius
    span = high - low
    unfolded = obstacle - low + obstacle_vel * times
    folded = low + span - np.abs(np.mod(unfolded, 2 * span) - span)
    robot_path = robot + robot_vel * times
    return np.min(np.linalg.norm(folded - robot_path, axis=-1))


coordinate = st.floats(1.0, 9.0)
velocity = st.floats(-3.0, 3.0)


@settings(max_examples=300, deadline=None)
@given(robot=st.tuples(coordinate, coordinate), heading=st.integers(0, 8), speed=st.floats(0.0, 12.0),
       obstacle=st.tuples(coordinate, coordinate), obstacle_vel=st.tuples(velocity, velocity),
       radius=st.floats(0.05, 0.9), dt=st.floats(0.01, 1.5))
def test_swept_collision_never_missed(robot, heading, speed, obstacle, obstacle_vel, radius, dt):
    params = PARAMS.replace(dt=dt, robot_speed=speed, obstacle_radius_max=1.0, obstacle_speed_max=4.3)
    state = world(robot, obstacle, obstacle_vel, radius, params=params)
    hit, closest = _hits(state, jnp.int32(heading), params)
    robot_vel = np.asarray(dynamics.action_velocity(jnp.int32(heading), params))
    sampled = _reference_closest(np.array(robot), robot_vel, np.clip(np.array(obstacle), radius, 10 - radius),
                                 np.array(obstacle_vel), radius, dt)
    reach = params.robot_radius + radius
    if sampled <= reach:
        assert hit, f"missed: sampled closest {sampled} <= {reach}"
    # Sampling can only overestimate the closest approach, by at most half a sample's travel.
    slack = (speed + np.linalg.norm(obstacle_vel)) * dt / 4000
    assert closest <= sampled + 1e-4
    assert closest >= sampled - slack - 1e-4


@jax.jit
def _hits_jit(state, action, params):
    robot_vel = dynamics.action_velocity(action, params)
    motion = dynamics.bouncing_motion(jax.random.key(0), state, params)
    hit = dynamics.obstacle_hits(state.robot_pos, robot_vel, motion, state, params)
    robot_at = state.robot_pos + robot_vel * motion.knot_time[..., None]
    relative = motion.knot_pos - robot_at
    from jaxplan.world.geometry import min_distance_linear

    return hit[0], min_distance_linear(relative[:-1], relative[1:]).min()


def _hits(state, action, params):
    state = state.replace(obstacle_pos=jnp.clip(state.obstacle_pos, state.obstacle_radius[:, None],
                                                10 - state.obstacle_radius[:, None]))
    hit, closest = _hits_jit(state, action, params)
    return bool(hit), float(closest)
