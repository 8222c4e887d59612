"""The alpha-beta tracker and planners that plan on its tracks."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from jaxplan.evaluation import perception, planners, rollouts, splits
from jaxplan.world import sensing
from jaxplan.world.registry import make


def _states(pos: np.ndarray, seen: np.ndarray, params):
    """States of one slot whose reports are `pos` (T, 2) where `seen` (T,), else missed."""
    env, _ = make("crossing")
    base = env.reset_env(jax.random.key(0), params)
    return [base.replace(obstacle_pos=jnp.asarray(p[None], jnp.float32),
                         obstacle_active=jnp.ones(1, bool),
                         sensing=base.sensing.replace(obstacle_offset=jnp.zeros((1, 2)), missed=jnp.asarray([not s]),
                                                      phantom=jnp.zeros(1, bool)))
            for p, s in zip(pos, seen)]


def _run(tracker, states, params):
    update = jax.jit(tracker.update)
    tracks, out = tracker.init(1), []
    for state in states:
        tracks = update(tracks, state, params)
        out.append(tracks)
    return out


def test_two_fixes_give_the_velocity_and_a_missed_report_coasts_on_it():
    _, params = make("crossing", max_obstacles=1)
    velocity = np.array([0.5, -0.25])
    pos = np.array([2.0, 3.0]) + velocity * params.dt * np.arange(8)[:, None]
    seen = np.array([1, 1, 1, 0, 0, 1, 1, 1], bool)
    tracks = _run(perception.make_alpha_beta(alpha=0.5, beta=0.1), _states(pos, seen, params), params)
    np.testing.assert_array_equal([int(t.hits[0]) for t in tracks], [1, 2, 3, 3, 3, 4, 5, 6])
    np.testing.assert_allclose(tracks[0].vel[0], [0, 0])
    for t, track in enumerate(tracks[1:], 1):
        np.testing.assert_allclose(track.vel[0], velocity, atol=1e-4)
        np.testing.assert_allclose(track.pos[0], pos[t], atol=1e-4)


def test_a_track_is_dropped_after_max_misses_and_a_far_report_restarts_it():
    _, params = make("crossing", max_obstacles=1)
    pos = np.array([[2.0, 2.0]] * 6 + [[6.0, 6.0]])
    seen = np.array([1, 1, 0, 0, 0, 1, 1], bool)
    tracks = _run(perception.make_alpha_beta(max_misses=2, gate=1.0), _states(pos, seen, params), params)
    assert [int(t.hits[0]) for t in tracks] == [1, 2, 2, 2, 0, 1, 1]
    np.testing.assert_allclose(tracks[-1].pos[0], [6.0, 6.0])


def test_alpha_beta_one_is_the_finite_difference_and_smaller_gains_filter_noise():
    _, params = make("crossing", max_obstacles=1)
    rng = np.random.default_rng(0)
    velocity = np.array([0.6, 0.0])
    truth = np.array([1.0, 5.0]) + velocity * params.dt * np.arange(40)[:, None]
    noisy = truth + rng.normal(0, 0.05, truth.shape)
    states = _states(noisy, np.ones(40, bool), params)
    raw = _run(perception.make_alpha_beta(alpha=1.0, beta=1.0), states, params)
    np.testing.assert_allclose(np.stack([t.vel[0] for t in raw[1:]]), np.diff(noisy, axis=0) / params.dt, atol=1e-3)
    smooth = _run(perception.make_alpha_beta(alpha=0.4, beta=0.05), states, params)
    error = lambda tracks: np.mean([np.linalg.norm(t.vel[0] - velocity) for t in tracks[20:]])  # noqa: E731
    assert error(smooth) < 0.4 * error(raw)


def test_a_lone_phantom_is_never_believed():
    _, params = make("crossing", max_obstacles=1)
    states = _states(np.array([[3.0, 3.0], [3.0, 3.0]]), np.array([1, 0], bool), params)
    tracker = perception.make_alpha_beta(confirm_hits=2)
    for state, tracks in zip(states, _run(tracker, states, params)):
        believed = perception.believed_state(state, tracks, tracker.confirm_hits, params)
        assert not bool(believed.obstacle_active[0])


def test_bad_gains_name_the_argument():
    with pytest.raises(ValueError, match=r"alpha must be in \(0, 1\]"):
        perception.make_alpha_beta(alpha=0.0)


def test_a_tracked_planner_is_a_recurrent_policy_with_batch_independent_episodes():
    env, params = make("circle_crossing", **sensing.level_overrides("medium"))
    tracker = perception.make_alpha_beta(**perception.TUNED["velocity_obstacle"]["medium"])
    policy = planners.tracked_planner_policy(planners.PLANNERS["velocity_obstacle"], params, tracker)
    key = splits.scenario_key("validation", "circle_crossing")
    run = jax.jit(lambda key, n: rollouts.rollout(env, params, policy, key, n), static_argnums=1)
    eight, three = run(key, 8), run(key, 3)
    np.testing.assert_array_equal(eight.length[:3], three.length)
    np.testing.assert_array_equal(eight.success[:3], three.success)
    assert int(jnp.sum(eight.length)) > 8


def test_tuned_gains_are_the_recorded_choice():
    import json
    import os

    from jaxplan.world import registry
    from studies.sensing import tune_trackers

    with open(os.path.join(os.path.dirname(__file__), "..", "docs", "tracker_tuning.json")) as f:
        record = json.load(f)
    assert record["split"] == "validation" and record["validation_seed"] == splits.VALIDATION_SEED
    assert record["scenarios"] == list(registry.evaluation_suite()) and record["levels"] == {
        level: sensing.LEVELS[level] for level in tune_trackers.NOISY_LEVELS}
    assert set(perception.TUNED) == set(record["planners"]) == set(planners.TUNED)
    for name, by_level in perception.TUNED.items():
        for level, gains in by_level.items():
            assert record["planners"][name][level]["chosen"] == gains, (name, level)


def test_tuning_commands_refuse_unknown_planners_in_one_line(capsys):
    from studies.planners import tune_planners
    from studies.sensing import tune_trackers

    for command in (tune_planners, tune_trackers):
        assert command.main(["--planners", "velocity_obstacle,teleport"]) == 2
        assert "--planners must be among" in capsys.readouterr().err
