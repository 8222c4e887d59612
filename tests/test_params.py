"""Bad params stop with a ValueError that names the field, before anything is traced."""

import pytest

import jaxplan
from jaxplan import EnvParams


@pytest.mark.parametrize(
    "overrides, field",
    [
        ({"robot_radius": -0.1}, "robot_radius"),
        ({"obstacle_radius_min": -0.2}, "obstacle_radius_min"),
        ({"obstacle_radius_min": 0.6, "obstacle_radius_max": 0.5}, "obstacle_radius_max"),
        ({"num_obstacles": 9, "max_obstacles": 8}, "num_obstacles"),
        ({"image_size": 400, "pixel_size": 0.1}, "pixel_size"),  # a 40 m window in a 10 m arena
        ({"dt": 0.0}, "dt"),
        ({"dt": float("inf")}, "dt"),
        ({"max_steps": 0}, "max_steps"),
        ({"channels": ("obstacles+walls",)}, "channels"),
        ({"action_speed_fractions": (0.5, 1.5)}, "action_speed_fractions"),
        ({"obstacle_speed_max": 50.0}, "obstacle_speed_max"),
        # issue 13's findings: each of these was accepted before
        ({"obstacle_radius_max": float("nan")}, "obstacle_radius_max"),  # made a ghost obstacle
        ({"robot_speed": float("inf")}, "robot_speed"),
        ({"goal_reward": float("nan")}, "goal_reward"),
        ({"time_weight": float("-inf")}, "time_weight"),
        ({"goal": (float("nan"), 9.0)}, "goal"),
        ({"start": (-1.0, 1.0)}, "start"),
        ({"goal": (9.9, 5.0)}, "goal"),  # the robot's disk would stick out of the arena
        ({"max_steps": 10.5}, "max_steps"),
        ({"num_obstacles": 1.5}, "num_obstacles"),
    ],
)
def test_bad_params_name_the_field(overrides, field):
    with pytest.raises(ValueError, match=f"EnvParams.{field}"):
        EnvParams(**overrides)
    with pytest.raises(ValueError, match=f"EnvParams.{field}"):
        jaxplan.make("crossing", **overrides)


def test_replace_validates_too():
    with pytest.raises(ValueError, match="EnvParams.dt"):
        EnvParams().replace(dt=-1.0)


def test_unknown_environment_and_field():
    with pytest.raises(ValueError, match="unknown environment 'nope'.*crossing"):
        jaxplan.make("nope")
    with pytest.raises(ValueError, match="unknown EnvParams field.*radius_of_robot"):
        jaxplan.make("crossing", radius_of_robot=0.3)


def test_scenario_needing_more_slots_says_so():
    env, params = jaxplan.make("trap", max_obstacles=8, num_obstacles=8)
    import jax

    with pytest.raises(ValueError, match="max_obstacles"):
        env.reset(jax.random.key(0), params)


def test_action_counts():
    assert EnvParams().num_actions == 9
    assert EnvParams(action_speed_fractions=(0.5, 1.0)).num_actions == 17


def test_a_batch_of_params_validates_member_by_member():
    # What `python -m jaxplan.sweep --set env.FIELD=...` builds: every leaf stacked over the members.
    import jax
    import jax.numpy as jnp

    stack = lambda *members: jax.tree.map(lambda *leaves: jnp.stack([jnp.asarray(x) for x in leaves]), *members)  # noqa: E731
    _, params = jaxplan.make("circle_crossing")
    batch = stack(params, params.replace(pixel_size=0.2, robot_radius=0.4))
    assert batch.pixel_size.shape == (2,) and batch.start[0].shape == (2,)
    with pytest.raises(ValueError, match="EnvParams.start must be"):  # the second member's x lies outside its 10 m
        params.replace(arena_width=jnp.array([20.0, 10.0]), start=(jnp.array([15.0, 15.0]), jnp.array([1.0, 1.0])))
