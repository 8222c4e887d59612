"""Checkpoints: a state restores exactly, and checkpoints from before the layers were named (or before the env
state had its mixture component) still do."""

import os

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from jaxplan.training import checkpoint


def _layers(names_and_shapes, seed=0):
    rng = np.random.default_rng(seed)
    return {name: {"kernel": jnp.asarray(rng.normal(size=shape), jnp.float32),
                   "bias": jnp.asarray(rng.normal(size=shape[-1:]), jnp.float32)}
            for name, shape in names_and_shapes}


CONV_NET = [("conv_0", (4, 4, 3, 2)), ("conv_1", (2, 2, 2, 3)), ("hidden", (12, 5)), ("q", (5, 9))]
LEGACY_CONV_NET = [("PatchConv_0", (4, 4, 3, 2)), ("PatchConv_1", (2, 2, 2, 3)), ("Dense_0", (12, 5)),
                   ("Dense_1", (5, 9))]


def _state(layers):
    params = {"params": layers}
    return {"params": params, "opt_state": (jnp.int32(3), {"mu": params}), "key": jax.random.key(7)}


def test_a_state_restores_exactly(tmp_path):
    state = _state(_layers(CONV_NET))
    checkpoint.save(str(tmp_path), 5, state, {"iteration": 5})
    like = jax.tree.map(jnp.zeros_like, state)
    restored, meta = checkpoint.restore(str(tmp_path), 5, like)
    assert meta == {"iteration": 5}
    np.testing.assert_array_equal(jax.random.key_data(restored["key"]), jax.random.key_data(state["key"]))
    for got, want in zip(jax.tree.leaves(restored["params"]), jax.tree.leaves(state["params"])):
        np.testing.assert_array_equal(got, want)


def test_a_checkpoint_with_flax_automatic_layer_names_restores_into_the_named_layers(tmp_path):
    legacy = _state(_layers(LEGACY_CONV_NET))
    checkpoint.save(str(tmp_path), 1, legacy, {})
    like = jax.tree.map(jnp.zeros_like, _state(_layers(CONV_NET, seed=1)))
    restored, _ = checkpoint.restore(str(tmp_path), 1, like)
    for new, old in zip(("conv_0", "conv_1", "hidden", "q"), ("PatchConv_0", "PatchConv_1", "Dense_0", "Dense_1")):
        for tree in (restored["params"], restored["opt_state"][1]["mu"]):
            np.testing.assert_array_equal(tree["params"][new]["kernel"], legacy["params"]["params"][old]["kernel"])
    assert int(restored["opt_state"][0]) == 3


def test_legacy_names_follow_creation_order_for_mlps_and_dueling_heads():
    mlp = _layers([("Dense_0", (6, 4)), ("Dense_1", (4, 4)), ("Dense_2", (4, 9))])
    assert list(checkpoint.rename_legacy_layers(mlp)) == ["mlp_0", "mlp_1", "q"]
    dueling = _layers([("PatchConv_0", (2, 2, 3, 2)), ("Dense_0", (8, 5)), ("Dense_1", (5, 1)), ("Dense_2", (5, 9))])
    renamed = checkpoint.rename_legacy_layers(dueling)
    assert list(renamed) == ["conv_0", "hidden", "value", "advantage"]
    assert renamed["value"]["kernel"].shape == (5, 1)


def test_any_other_mismatch_still_fails(tmp_path):
    checkpoint.save(str(tmp_path), 1, _state(_layers(CONV_NET)), {})
    like = jax.tree.map(jnp.zeros_like, _state(_layers(CONV_NET[:2] + [("hidden", (12, 7)), ("q", (7, 9))])))
    with pytest.raises(ValueError):
        checkpoint.restore(str(tmp_path), 1, like)


def test_a_checkpoint_from_before_the_mixture_component_restores_it_as_no_component(tmp_path):
    # Written before EnvState had `component`: the same state without that leaf.
    old = {**_state(_layers(CONV_NET)), "env_state": {"time": jnp.arange(4, dtype=jnp.int32)}}
    checkpoint.save(str(tmp_path), 2, old, {})
    like = jax.tree.map(jnp.zeros_like, {**old, "env_state": {"time": old["env_state"]["time"],
                                                              "component": jnp.ones(4, jnp.int32)}})
    restored, _ = checkpoint.restore(str(tmp_path), 2, like)
    np.testing.assert_array_equal(restored["env_state"]["time"], old["env_state"]["time"])
    np.testing.assert_array_equal(restored["env_state"]["component"], np.full(4, -1, np.int32))
    np.testing.assert_array_equal(restored["params"]["params"]["q"]["kernel"], old["params"]["params"]["q"]["kernel"])
    # Only that leaf may be missing: any other one is still an error.
    like["env_state"]["speed"] = jnp.zeros(4)
    with pytest.raises(ValueError, match="env_state/speed is only in the state to restore into"):
        checkpoint.restore(str(tmp_path), 2, like)


def _three_checkpoints(folder):
    states = [_state(_layers(CONV_NET, seed=step)) for step in (1, 2, 3)]
    for step, state in zip((1, 2, 3), states):
        checkpoint.save(folder, step, state, {"iteration": step})
    return states


def _largest_file(folder):
    files = [os.path.join(root, name) for root, _, names in os.walk(folder) for name in names]
    return max(files, key=os.path.getsize)


def _corrupt_bytes(path):
    with open(path, "r+b") as f:
        f.seek(os.path.getsize(path) // 2)
        f.write(os.urandom(64))


def _truncate(path):
    with open(path, "r+b") as f:
        f.truncate(os.path.getsize(path) // 3)


def _delete_metadata(step_dir):
    for root, _, names in os.walk(step_dir):
        for name in names:
            if "metadata" in name.lower():
                os.remove(os.path.join(root, name))


@pytest.mark.parametrize("damage", ["bytes", "truncate", "metadata"])
def test_a_corrupt_latest_checkpoint_falls_back_to_the_newest_intact_one(tmp_path, damage):
    folder = str(tmp_path)
    states = _three_checkpoints(folder)
    step_dir = os.path.join(folder, "3")
    {"bytes": lambda: _corrupt_bytes(_largest_file(step_dir)), "truncate": lambda: _truncate(_largest_file(step_dir)),
     "metadata": lambda: _delete_metadata(step_dir)}[damage]()
    with pytest.raises(ValueError, match="does not match its digest"):
        checkpoint.verify(folder, 3)
    like = jax.tree.map(jnp.zeros_like, states[0])
    with pytest.warns(UserWarning, match="skipped corrupt checkpoint.*step 3.*using step 2"):
        step, restored, meta = checkpoint.restore_latest(folder, like)
    assert step == 2 and meta == {"iteration": 2}
    for got, want in zip(jax.tree.leaves(restored["params"]), jax.tree.leaves(states[1]["params"])):
        np.testing.assert_array_equal(got, want)


def test_no_intact_checkpoint_is_one_line(tmp_path):
    folder = str(tmp_path)
    states = _three_checkpoints(folder)
    for step in (1, 2, 3):
        _corrupt_bytes(_largest_file(os.path.join(folder, str(step))))
    with pytest.raises(ValueError, match="no intact checkpoint") as error:
        checkpoint.restore_latest(folder, jax.tree.map(jnp.zeros_like, states[0]))
    assert "\n" not in str(error.value)
    assert sorted(f for f in os.listdir(folder) if f.endswith(".sha256")) == ["1.sha256", "2.sha256", "3.sha256"]


def test_params_files_carry_a_digest_and_a_damaged_one_is_refused(tmp_path):
    folder = str(tmp_path)
    params = {"params": _layers(CONV_NET)}
    path = checkpoint.save_params(folder, 4, params, {"env_steps": 4})
    raw, meta = checkpoint.load_params(folder, 4)
    assert meta == {"env_steps": 4}
    np.testing.assert_array_equal(raw["params"]["q"]["kernel"], params["params"]["q"]["kernel"])
    _corrupt_bytes(path)
    with pytest.raises(ValueError, match="does not match its digest"):
        checkpoint.load_params(folder, 4)


@pytest.mark.parametrize("keep, kept", [(2, [40, 50]), (0, [10, 20, 30, 40, 50])])
def test_params_files_keep_the_newest_or_every_one(tmp_path, keep, kept):
    for step in (10, 20, 30, 40, 50):
        checkpoint.save_params(str(tmp_path), step, {"w": np.full(3, step, np.float32)}, {"env_steps": step},
                               keep=keep)
    assert checkpoint.params_steps(str(tmp_path)) == kept
    assert sorted(os.listdir(tmp_path)) == sorted(f"{s}.msgpack{suffix}" for s in kept for suffix in ("", ".sha256"))
    raw, meta = checkpoint.load_params(str(tmp_path), kept[0])
    assert meta["env_steps"] == kept[0] and raw["w"].tolist() == [kept[0]] * 3
