"""The three splits: suite episodes that really differ, and training, validation and test apart."""

import functools

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import jaxplan
from jaxplan.agents import common, dqn, seed_keys
from jaxplan.agents.config import TrainConfig
from jaxplan.evaluation import splits
from jaxplan.world import registry, scenarios

EPISODES = 2000  # as conftest.reset_episodes draws them


def _fingerprints(states) -> list[bytes]:
    """One byte string per episode: where the robot starts and where its goal is."""
    both = np.concatenate([np.asarray(states.robot_pos), np.asarray(states.goal)], -1)
    return [row.tobytes() for row in both]


def _distinct(values) -> int:
    """How many different rows (episodes) `values` holds, bit for bit."""
    rows = np.asarray(values).reshape(len(values), -1)
    return len({row.tobytes() for row in rows})


@pytest.mark.parametrize("name", registry.evaluation_suite())
def test_every_suite_scenario_is_a_distribution(name, reset_episodes):
    states = reset_episodes(name)
    active = states.obstacle_active
    assert _distinct(states.robot_pos) == EPISODES and _distinct(states.goal) == EPISODES
    assert np.std(states.robot_pos, 0).min() > 0.1  # metres, not rounding noise
    layouts = np.where(active[..., None], states.obstacle_pos, 0.0)
    assert _distinct(layouts) == EPISODES and np.std(layouts[:, 0], 0).min() > 0.1
    speed = np.linalg.norm(states.obstacle_vel, axis=-1)
    moving = active & (speed > 0)
    if moving.any():  # every mover's speed is drawn per episode, over most of its range
        # (a single float32 speed or radius may repeat by chance among 2000 draws; 99% may not)
        assert _distinct(np.where(moving, speed, 0.0)) >= 0.99 * EPISODES and np.ptp(speed[moving]) > 0.15
    if name != "trap":  # the trap's disks are all alike; its U varies (the next test)
        assert _distinct(np.where(active, states.obstacle_radius, 0.0)) >= 0.99 * EPISODES


def _trap_shape(states):
    """Each U's half-width, arm length and tilt from the reference (degrees), from its disk centres."""
    base = states.obstacle_pos[:, :scenarios.TRAP_BASE_DISKS]
    arms = states.obstacle_pos[:, scenarios.TRAP_BASE_DISKS:]
    left_end, right_end = arms[:, scenarios.TRAP_ARM_DISKS - 1], arms[:, -1]
    half_width = np.linalg.norm(base[:, -1] - base[:, 0], axis=-1) / 2
    depth = np.linalg.norm(left_end - base[:, 0], axis=-1)
    axis = base[:, scenarios.TRAP_BASE_DISKS // 2] - (left_end + right_end) / 2
    reference = states.goal - states.path[:, 0]
    cross = reference[:, 0] * axis[:, 1] - reference[:, 1] * axis[:, 0]
    tilt = np.degrees(np.arctan2(cross, np.sum(reference * axis, -1)))
    return half_width, depth, tilt


def test_the_trap_varies_in_size_place_and_tilt_and_keeps_its_wall_shut(reset_episodes):
    states = reset_episodes("trap")
    half_width, depth, tilt = _trap_shape(states)
    np.testing.assert_array_less(scenarios.TRAP_HALF_WIDTH[0] - 1e-4, half_width)
    np.testing.assert_array_less(half_width, scenarios.TRAP_HALF_WIDTH[1] + 1e-4)
    assert np.ptp(half_width) > 0.6 and np.ptp(depth) > 0.9 and np.ptp(tilt) > 30 and np.abs(tilt).max() <= 25.01
    along = np.sum((states.obstacle_pos[:, 4] - states.path[:, 0]) * (states.goal - states.path[:, 0]), -1)
    along /= np.sum((states.goal - states.path[:, 0]) ** 2, -1)
    assert np.ptp(along) > 0.12  # the base's centre moves along the reference
    # No gap: the chain base, then each arm, has neighbours closer than a disk's diameter.
    base = states.obstacle_pos[:, :scenarios.TRAP_BASE_DISKS]
    arms = states.obstacle_pos[:, scenarios.TRAP_BASE_DISKS:].reshape(EPISODES, 2, scenarios.TRAP_ARM_DISKS, 2)
    chains = [base, np.concatenate([base[:, :1], arms[:, 0]], 1), np.concatenate([base[:, -1:], arms[:, 1]], 1)]
    gaps = [np.linalg.norm(np.diff(chain, axis=1), axis=-1).max() for chain in chains]
    assert max(gaps) < 2 * scenarios.TRAP_DISK_RADIUS
    # Open toward the robot: the straight reference crosses the base, never an arm.
    def crosses(p, q, a, b):
        cross = lambda u, v: u[..., 0] * v[..., 1] - u[..., 1] * v[..., 0]  # noqa: E731
        r, s = q - p, b - a
        t, u = cross(a - p, s) / cross(r, s), cross(a - p, r) / cross(r, s)
        return (t >= 0) & (t <= 1) & (u >= 0) & (u <= 1)
    start, goal = states.path[:, 0], states.goal
    assert np.all(crosses(start, goal, base[:, 0], base[:, -1]))
    assert not np.any(crosses(start, goal, base[:, 0], arms[:, 0, -1]) | crosses(start, goal, base[:, -1],
                                                                                   arms[:, 1, -1]))


def test_deterministic_cases_stay_out_of_the_suite_and_training():
    env, params = jaxplan.make("head_on_exact")
    states = jax.vmap(env.reset_env, in_axes=(0, None))(jax.random.split(jax.random.key(0), 8), params)
    assert _distinct(states.robot_pos) == 1 and _distinct(states.obstacle_pos) == 1  # it ignores its key
    assert "head_on_exact" not in registry.evaluation_suite() and "head_on_exact" not in registry.MIXTURE


def _training_resets(config: TrainConfig, iterations: int = 32):
    """Every reset of a short run, built as `python -m jaxplan.train` builds its keys: the first
    states of each env and seed, and the state each stored step's key resets to (collect steps
    only; the scan's learn steps draw no episode)."""
    trainer = dqn.make_train(config)
    states = jax.jit(jax.vmap(trainer.init))(seed_keys(config))
    first = jax.tree.map(lambda x: x.reshape(-1, *x.shape[2:]), states.env_state)
    collect = jax.jit(jax.vmap(functools.partial(dqn.collect_step, trainer, common.hyperparams(config)),
                               in_axes=(0, None)))
    for iteration in range(iterations):
        states, _ = collect(states, jnp.int32(iteration))
    step_keys = jax.random.wrap_key_data(states.replay.items["step_key"].reshape(-1, 2))
    later = jax.jit(jax.vmap(trainer.env.reset_for_step, in_axes=(0, None)))(step_keys, trainer.env_params)
    return _fingerprints(first) + _fingerprints(later)


def test_training_validation_and_test_episodes_are_apart(reset_episodes):
    # Training on crossing (a mixture draws its components' episodes from a further split of each
    # reset key, so it is further still from the evaluation streams, which call the scenario directly).
    config = TrainConfig(num_envs=8, num_seeds=2, total_env_steps=256, log_every=256, checkpoint_every=256,
                         learning_starts=255, buffer_size=256, batch_size=8, conv_features=(4, 4, 4), hidden=8,
                         eval_episodes=0)
    trained = set(_training_resets(config))
    assert len(trained) == 2 * 8 * (1 + 32)  # every reset key of 2 seeds x 8 envs x 32 steps gives its own episode
    for name in registry.evaluation_suite():
        validation = set(_fingerprints(reset_episodes(name, "validation")))
        test = set(_fingerprints(reset_episodes(name, "test")))
        assert len(validation) == len(test) == EPISODES, name
        assert not validation & test, name
        if name == config.env:
            assert not trained & validation and not trained & test


def test_held_out_roots_cannot_train_and_the_old_test_root_is_retired():
    assert splits.TEST_SEED not in splits.RETIRED_TEST_SEEDS and splits.VALIDATION_SEED != splits.TEST_SEED
    for seed in (splits.TEST_SEED, splits.VALIDATION_SEED, *splits.RETIRED_TEST_SEEDS):
        with pytest.raises(ValueError, match="TrainConfig.seed must be none of the held-out split roots"):
            dqn.make_train(TrainConfig(seed=seed))  # checked where a trainer is made: the config imports no split
    with pytest.raises(ValueError, match="split"):
        splits.scenario_key("train", "crossing")
