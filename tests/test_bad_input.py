"""Bad input where values enter: a ValueError that names the field, never a silent acceptance or a traceback.
Each case here was accepted or answered with a traceback before (issue 32's fault campaign)."""

import json

import jax
import jax.numpy as jnp
import pytest

import jaxplan
from jaxplan.cli import common
from jaxplan.cli import train as train_cli


@pytest.mark.parametrize("value", ["abc", None, [1.0], 1j, object()])
def test_env_params_refuse_what_is_no_number(value):
    with pytest.raises(ValueError, match=r"^EnvParams\.dt must be a real number, got "):
        jaxplan.make("crossing", dt=value)


def test_a_config_whose_env_override_is_no_number_ends_in_one_line(tmp_path, capsys):
    path = tmp_path / "bad.yaml"
    path.write_text("env: crossing\nenv_overrides:\n- [dt, abc]\n")
    assert train_cli.main(["--config", str(path), "--run-dir", str(tmp_path / "run")]) == 2
    assert capsys.readouterr().err == "error: EnvParams.dt must be a real number, got 'abc'\n"


@pytest.mark.parametrize("suffix,text", [(".yaml", "gamma: 0.9\nnum_envs: 8\ngamma: 0.99\n"),
                                         (".json", '{"gamma": 0.9, "num_envs": 8, "gamma": 0.99}')])
def test_a_config_file_may_not_give_a_field_twice(tmp_path, suffix, text):
    path = tmp_path / f"twice{suffix}"
    path.write_text(text)
    with pytest.raises(ValueError, match=r"field\(s\) \['gamma'\] given more than once"):
        common.read_config_file(str(path))
    path.write_text(text.replace("gamma: 0.99\n", "").replace(', "gamma": 0.99', ""))
    assert common.read_config_file(str(path)) == {"gamma": 0.9, "num_envs": 8}


def test_nested_mappings_keep_their_own_keys(tmp_path):
    path = tmp_path / "nested.yaml"
    path.write_text("a: {x: 1}\nb: {x: 2}\n")
    assert common.read_config_file(str(path)) == {"a": {"x": 1}, "b": {"x": 2}}
    assert json.loads('{"a": {"x": 1}, "b": {"x": 2}}', object_pairs_hook=common._json_without_repeats)


@pytest.mark.parametrize("flag,field", [("--keep-params", "keep_params"), ("--hidden", "hidden"),
                                        ("--num-envs", "num_envs")])
def test_integer_fields_stay_below_the_devices_int32(flag, field):
    args = train_cli.build_parser().parse_args([flag, "99999999999999999999999"])
    with pytest.raises(ValueError, match=rf"^TrainConfig\.{field} must be an integer below 2\*\*31"):
        train_cli.config_from_args(args)


@pytest.mark.parametrize("value", [float("nan"), float("inf"), "heavy"])
def test_gymnax_params_must_be_finite_numbers(value):
    with pytest.raises(ValueError, match=r"CartPole-v1's params\.gravity must be a finite number"):
        jaxplan.make("gymnax:CartPole-v1", gravity=value)
    assert jaxplan.make("gymnax:CartPole-v1", gravity=9.0)[1].gravity == 9.0


@pytest.fixture(scope="module")
def crossing_start():
    env, params = jaxplan.make("crossing")
    return env, params, env.reset(jax.random.key(0), params)[1]


def test_an_action_that_is_not_a_scalar_is_a_value_error_naming_its_shape(crossing_start):
    env, params, state = crossing_start
    with pytest.raises(ValueError, match=r"action must be one env's action, a scalar, got shape \(2,\)"):
        env.step(jax.random.key(1), state, jnp.array([1, 2]), params)


@pytest.mark.parametrize("jit", [False, True])
def test_a_state_of_another_scenario_is_a_value_error_naming_the_field_and_the_shapes(crossing_start, jit):
    env, params, _ = crossing_start
    trap, trap_params = jaxplan.make("trap")
    state = trap.reset(jax.random.key(0), trap_params)[1]  # 19 obstacle slots; crossing has 8
    step = jax.jit(env.step) if jit else env.step
    with pytest.raises(ValueError, match=r"state.obstacle_pos has shape \(19, 2\), but the crossing env's states "
                                         r"have \(8, 2\)"):
        step(jax.random.key(1), state, 0, params)


def test_a_robot_so_far_out_that_its_reward_overflows_is_a_flagged_collision(crossing_start):
    env, params, state = crossing_start
    far = state.replace(robot_pos=jnp.array([1e30, 1e30], jnp.float32))  # finite, but its reward was NaN
    _, _, reward, terminated, _, info = env.step(jax.random.key(1), far, 0, params)
    assert float(reward) == params.collision_reward and bool(terminated) and bool(info["state_error"])


def test_a_network_too_large_for_memory_is_blamed_on_its_own_fields(tmp_path, capsys):
    """--hidden 99999999 was blamed on buffer_size."""
    assert train_cli.main(["--hidden", "99999999", "--run-dir", str(tmp_path / "run")]) == 2
    err = capsys.readouterr().err
    assert err.startswith("error: TrainConfig.hidden is too large: the run's state needs about ") and (
        "which hidden and conv_features size" in err), err
