"""Classical planners: each solves the trivial case, and each fails where it must."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import jaxplan
from jaxplan.evaluation import planners, rollouts, splits


def _outcomes(planner, scenario, episodes=8, **overrides):
    """Validation episodes of `scenario` (never the test split)."""
    env, params = jaxplan.make(scenario, **overrides)
    rollout = jax.jit(lambda key: rollouts.rollout(env, params, planners.planner_policy(planner, params), key,
                                                     episodes))
    return rollout(splits.scenario_key("validation", scenario))


def test_lookahead_point_by_hand():
    params = jaxplan.EnvParams(max_path_points=3)
    state = jaxplan.new_state(params, jnp.array([1.0, 1.5]), jnp.array([4.0, 3.0]), jnp.zeros((8, 2)),
                              jnp.zeros((8, 2)), jnp.ones(8), jnp.zeros(8, bool),
                              path=jnp.array([[0.0, 1.0], [4.0, 1.0], [4.0, 3.0]]))
    # Closest point (1, 1); 1 m on is (2, 1); 4 m on turns the corner to (4, 2); past the end stays at the end.
    np.testing.assert_allclose(planners.lookahead_point(state, 1.0), [2.0, 1.0], atol=1e-6)
    np.testing.assert_allclose(planners.lookahead_point(state, 4.0), [4.0, 2.0], atol=1e-6)
    np.testing.assert_allclose(planners.lookahead_point(state, 50.0), [4.0, 3.0], atol=1e-6)


@pytest.mark.parametrize("name", sorted(planners.PLANNERS))
def test_every_planner_reaches_an_empty_goal(name):
    stats = _outcomes(planners.PLANNERS[name], "crossing", num_obstacles=0)
    assert np.all(stats.success), name


def test_potential_field_is_trapped_and_follower_crashes():
    # The README's claim: the field never leaves the U (0% success on the trap, every episode a timeout).
    trapped = _outcomes(planners.PLANNERS["potential_field"], "trap", episodes=32)
    assert not np.any(trapped.success) and np.all(trapped.timeout)
    crashed = _outcomes(planners.reference_follower, "head_on_exact")
    assert np.all(crashed.collision)


@pytest.mark.parametrize("name", ["vortex_field", "velocity_obstacle"])
def test_symmetry_breaking_planners_pass_a_head_on_ball(name):
    stats = _outcomes(planners.PLANNERS[name], "head_on_exact")
    assert np.all(stats.success), name


def test_dynamic_window_passes_every_crossing_ball():
    # Tuning saw it succeed in all 100 validation episodes of crossing_angle; these are the first 16.
    stats = _outcomes(planners.PLANNERS["dynamic_window"], "crossing_angle", episodes=16)
    assert np.all(stats.success)


def test_tuned_values_are_the_recorded_choice():
    import json
    import os

    path = os.path.join(os.path.dirname(__file__), "..", "docs", "planner_tuning.json")
    with open(path) as f:
        record = json.load(f)
    for name, values in planners.TUNED.items():
        assert record["planners"][name]["chosen"] == values, name
    assert record["split"] == "validation" and record["validation_seed"] == splits.VALIDATION_SEED
    assert record["scenarios"] == list(jaxplan.world.registry.evaluation_suite())


def test_inactive_slots_never_block():
    # Inactive slots may sit anywhere (bouncing folds them into the arena); one overlapping the robot
    # must not count as a collision now.
    params = jaxplan.EnvParams()
    state = jaxplan.new_state(params, jnp.array([1.0, 1.0]), jnp.array([9.0, 9.0]),
                              jnp.full((8, 2), 1.1), jnp.zeros((8, 2)), jnp.full(8, 0.3), jnp.zeros(8, bool))
    assert np.isinf(planners.time_to_collision(state, jnp.array([1.0, 0.0]), params, 2.0))
