"""The Q-network: patch convolution equals XLA's, torsos by observation rank, dueling head, replay size."""

import dataclasses

import jax
import jax.numpy as jnp
import numpy as np

import jaxplan
from jaxplan import dqn
from jaxplan.config import PRESETS, TrainConfig
from jaxplan.networks import QNetwork


def test_patch_convolution_matches_xla_convolution():
    obs = jax.random.randint(jax.random.key(0), (2, 80, 80, 3), 0, 256).astype(jnp.uint8)
    xla = QNetwork(9, conv_impl="xla")
    params = xla.init(jax.random.key(1), obs)
    renamed = {"params": {name.replace("Conv", "PatchConv"): leaf for name, leaf in params["params"].items()}}
    patches = QNetwork(9, conv_impl="patches")
    np.testing.assert_allclose(patches.apply(renamed, obs), xla.apply(params, obs), atol=1e-4)
    grads_xla = jax.grad(lambda p: xla.apply(p, obs).sum())(params)
    grads_patch = jax.grad(lambda p: patches.apply(p, obs).sum())(renamed)
    for name in params["params"]:
        np.testing.assert_allclose(grads_patch["params"][name.replace("Conv", "PatchConv")]["kernel"],
                                   grads_xla["params"][name]["kernel"], rtol=1e-3, atol=1e-3)


def test_nature_torso_shapes_and_flat_mlp():
    obs = jnp.zeros((3, 80, 80, 3), jnp.uint8)
    params = QNetwork(9).init(jax.random.key(0), obs)
    shapes = {k: v["kernel"].shape for k, v in params["params"].items()}
    assert shapes["PatchConv_0"] == (8, 8, 3, 32) and shapes["PatchConv_2"] == (3, 3, 64, 64)
    assert shapes["Dense_0"] == (6 * 6 * 64, 512) and shapes["Dense_1"] == (512, 9)
    flat = QNetwork(4).init(jax.random.key(0), jnp.zeros((3, 7)))
    assert flat["params"]["Dense_0"]["kernel"].shape == (7, 256)


def test_dueling_head_centres_advantages():
    net = QNetwork(5, dueling=True, conv_features=(4, 4, 4), hidden=8)
    obs = jax.random.randint(jax.random.key(0), (4, 80, 80, 3), 0, 256).astype(jnp.uint8)
    params = net.init(jax.random.key(1), obs)
    q = net.apply(params, obs)
    value = net.apply(params, obs, method=lambda module, o: module(o).mean(-1))
    assert q.shape == (4, 5)
    np.testing.assert_allclose(q.mean(-1), value, atol=1e-5)


def test_paper_replay_fits_in_100_megabytes():
    config = TrainConfig(**PRESETS["paper"])
    trainer = dqn.make_train(config)
    state = jax.eval_shape(trainer.init, jax.random.key(0))  # shapes only, nothing allocated
    replay_bytes = sum(leaf.size * leaf.dtype.itemsize for leaf in jax.tree.leaves(state.replay.items))
    assert config.buffer_size == 200_000
    assert replay_bytes <= 100e6, f"{replay_bytes / 1e6:.1f} MB"
    frames = 200_000 * 80 * 80 * 3
    assert replay_bytes < frames / 30  # a frame buffer would need 3.8 GB


def test_mixed_configs_build():
    env, params = jaxplan.make("trap")
    trainer = dqn.make_train(dataclasses.replace(TrainConfig(), env="trap"))
    assert trainer.env_params.max_obstacles == params.max_obstacles
