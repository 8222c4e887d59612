"""The detector of jaxplan.world.sensing: off by default to the bit, and its draws as its params say."""

import dataclasses
import re

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from jaxplan.world import sensing
from jaxplan.world.params import EnvParams
from jaxplan.world.registry import make

TRUTH = sensing.Detector(reset=lambda key, state, params: state, step=lambda key, before, after, params: after)
"""A detector that leaves every state perfectly perceived: the world as it was before sensing existed."""


def _trajectory(env, params, steps: int, episodes: int = 16):
    """Observations and states of `episodes` episodes over `steps` steps (auto-reset), one jitted scan."""

    def run(key):
        obs, state = jax.vmap(env.reset, in_axes=(0, None))(jax.random.split(key, episodes), params)

        def body(carry, t):
            obs, state = carry
            keys = jax.random.split(jax.random.fold_in(key, t), episodes)
            actions = jax.random.randint(jax.random.fold_in(key, -t - 1), (episodes,), 0, params.num_actions)
            obs, state, *_ = jax.vmap(env.step, in_axes=(0, 0, 0, None))(keys, state, actions, params)
            return (obs, state), (obs, state)

        return jax.lax.scan(body, (obs, state), jnp.arange(steps))[1]

    return jax.jit(run)(jax.random.key(3))


def test_zero_noise_gives_the_frames_and_states_of_a_perfect_sensor_bit_for_bit():
    env, params = make("circle_crossing")
    noisy_off = _trajectory(env, params, 40)
    perfect = _trajectory(dataclasses.replace(env, detector=TRUTH), params, 40)
    np.testing.assert_array_equal(noisy_off[0], perfect[0])
    for name in ("obstacle_active", "time", "collided"):
        np.testing.assert_array_equal(getattr(noisy_off[1], name), getattr(perfect[1], name))
    # Bit for bit under XLA's default CPU code generation; the suite's faster one (conftest: the older fusion
    # emitters) rounds the same dynamics differently in the two programs, by about 1e-5 m after 40 steps.
    for name in ("robot_pos", "obstacle_pos", "obstacle_vel"):
        np.testing.assert_allclose(getattr(noisy_off[1], name), getattr(perfect[1], name), rtol=0, atol=1e-4)
    assert int(np.sum(noisy_off[0] > 0)) > 0


_ENV, _ = make("circle_crossing")
_RESETS = jax.jit(jax.vmap(_ENV.reset_env, in_axes=(0, None)))


def _reset_sensing(params: EnvParams, episodes: int = 4000):
    """Reset states of circle_crossing under `params` (one compile for every test: the params are traced and
    all of these tests keep max_sensing_latency at 2)."""
    return _RESETS(jax.random.split(jax.random.key(5), episodes), params)


def test_reported_positions_misses_phantoms_and_pose_follow_the_params():
    _, params = make("circle_crossing", sensing_position_noise=0.1, sensing_miss_probability=0.2,
                     sensing_false_positive_rate=0.3, sensing_pose_noise=0.05, max_sensing_latency=2)
    states = _reset_sensing(params)
    active, s = np.asarray(states.obstacle_active), states.sensing
    offsets = np.asarray(s.obstacle_offset)[active & ~np.asarray(s.phantom)]
    n = offsets.size
    assert abs(offsets.mean()) < 4 * 0.1 / np.sqrt(n)
    assert offsets.std() == pytest.approx(0.1, rel=0.05)
    missed = np.asarray(s.missed)
    assert not missed[~active].any()
    rate = missed[active].mean()
    assert abs(rate - 0.2) < 4 * np.sqrt(0.2 * 0.8 / active.sum())
    phantom = np.asarray(s.phantom)
    assert not phantom[active].any()
    assert abs(phantom[~active].mean() - 0.3) < 4 * np.sqrt(0.3 * 0.7 / (~active).sum())
    pos, seen = jax.vmap(sensing.perceived_obstacles)(states)
    half_window = params.image_size * params.pixel_size / 2
    away = np.abs(np.asarray(pos) - np.asarray(states.robot_pos)[:, None])[phantom]
    assert away.max() <= half_window + 1e-5 and away.min() >= 0
    np.testing.assert_array_equal(seen, (active & ~missed) | phantom)
    assert np.asarray(s.robot_offset).std() == pytest.approx(0.05, rel=0.05)


def test_latency_reports_where_the_obstacles_were():
    env, params = make("circle_crossing", sensing_latency=2, max_sensing_latency=3)
    _, states = _trajectory(env, params, 6, episodes=8)
    unbroken = np.asarray(states.time)[-1] == 6  # episodes that did not end (and reset) within the 6 steps
    assert unbroken.sum() >= 4
    truth = np.asarray(states.obstacle_pos)[:, unbroken]
    reported = np.asarray(jax.vmap(jax.vmap(sensing.perceived_obstacles))(states)[0])[:, unbroken]
    np.testing.assert_allclose(reported[2:], truth[:-2], atol=1e-6)
    prev = np.asarray(jax.vmap(jax.vmap(sensing.perceived_prev_obstacles))(states)[0])[:, unbroken]
    np.testing.assert_allclose(prev[3:], truth[:-3], atol=1e-6)
    assert np.abs(truth[-1] - truth[-3]).max() > 0.1  # the obstacles did move


def test_randomised_levels_are_drawn_per_episode_below_the_params():
    _, params = make("circle_crossing", sensing_position_noise=0.1, sensing_miss_probability=0.2, sensing_latency=2,
                     max_sensing_latency=2, sensing_randomise=1.0)
    levels = _reset_sensing(params).sensing.levels
    noise, latency = np.asarray(levels.position_noise), np.asarray(levels.latency)
    assert noise.min() >= 0 and noise.max() <= 0.1 and noise.std() > 0.02
    assert np.asarray(levels.miss_probability).max() <= 0.2
    assert set(np.unique(latency)) == {0, 1, 2}


def test_the_truth_decides_collisions_whatever_is_perceived():
    env, params = make("crossing", sensing_false_positive_rate=1.0)

    @jax.jit
    def phantoms_only(key):
        state = env.reset_env(key, params)
        empty = state.replace(obstacle_active=jnp.zeros_like(state.obstacle_active))
        state = env.detector.reset(key, empty, params)
        _, _, terminated, _, info = env.transition(key, state, jnp.int32(0), params)
        drawn = lambda s: jnp.sum(env.observe(s, params)[..., 0] > 0)  # noqa: E731
        return sensing.perceived_obstacles(state)[1], drawn(state) - drawn(empty), terminated, info["collision"]

    seen, extra_pixels, terminated, collision = phantoms_only(jax.random.key(0))
    assert bool(jnp.all(seen))  # every empty slot reports a phantom, drawn in the obstacle channel
    assert int(extra_pixels) > 0
    assert not bool(collision) and not bool(terminated)


@pytest.mark.parametrize("field, value, needle", [
    ("sensing_position_noise", -0.1, "sensing_position_noise must be in [0, 10] (m, the arena's smaller side)"),
    ("sensing_pose_noise", 1e30, "sensing_pose_noise must be in [0, 10]"),
    ("position_noise", 1e30, "position_noise must be in [0, 10]"),  # the fuzz test's NaN reward, 2026-12-17
    ("sensing_miss_probability", 1.0, "sensing_miss_probability must be in [0, 1)"),
    ("sensing_false_positive_rate", 1.5, "sensing_false_positive_rate must be in [0, 1]"),
    ("sensing_latency", 1, "sensing_latency must be in [0, max_sensing_latency=0]"),
    ("sensing_randomise", 0.5, "sensing_randomise must be 0 or 1"),
    ("sensing_tracker", 0.5, "sensing_tracker must be 0 or 1"),
    ("tracker_alpha", 0.0, "tracker_alpha must be in (0, 1]"),
    ("tracker_beta", 2.5, "tracker_beta must be in [0, 2]"),
    ("tracker_gate", 0.0, "tracker_gate must be > 0 (m)"),
    ("tracker_confirm_hits", 0, "tracker_confirm_hits must be >= 1"),
    ("tracker_confirm_hits", 1.5, "tracker_confirm_hits must be a whole number"),
    ("tracker_max_misses", -1, "tracker_max_misses must be >= 0"),
])
def test_bad_sensing_params_name_the_field(field, value, needle):
    with pytest.raises(ValueError, match=re.escape(needle)):
        EnvParams(**{field: value})


def test_levels_are_valid_params_and_unknown_levels_are_refused():
    for level in sensing.LEVELS:
        make("random", **sensing.level_overrides(level))
    with pytest.raises(ValueError, match="unknown sensing level 'loud'"):
        sensing.level_overrides("loud")


def test_the_study_configs_noise_ranges_are_the_comparisons_levels():
    # The sensing study's configs (YAML beside the package) spell the levels out; they must stay the world's.
    import pathlib

    import yaml

    configs = pathlib.Path(__file__).resolve().parents[1] / "studies" / "sensing" / "configs"
    for name, level in (("mixture-pqn-sensing", "high"), ("mixture-pqn-tracks", "high"),
                        ("mixture-pqn-tracks-medium", "medium"), ("mixture-pqn-tracks-finetune-third", "high")):
        overrides = dict((k, v) for k, v in yaml.safe_load((configs / f"{name}.yaml").read_text())["env_overrides"])
        assert {k: overrides[k] for k in sensing.LEVELS[level]} == sensing.LEVELS[level], name
        assert overrides["sensing_randomise"] == 1.0 and overrides["max_sensing_latency"] == sensing.MAX_LATENCY


def test_the_worlds_tracker_defaults_are_the_evaluation_trackers():
    import inspect

    from jaxplan.evaluation import perception

    defaults = EnvParams()
    signature = inspect.signature(perception.make_alpha_beta).parameters
    for name in ("alpha", "beta", "gate", "confirm_hits", "max_misses"):
        assert getattr(defaults, f"tracker_{name}") == signature[name].default
    assert all(getattr(defaults, f"tracker_{k}") == v for k, v in perception.DEFAULT_GAINS.items())
    assert defaults.sensing_tracker == 0.0  # off: the image is drawn from the reports, as before the tracker
