"""The Q-network: patch convolution equals XLA's, torsos by observation rank, dueling head, replay size."""

import dataclasses

import chex
import jax
import jax.numpy as jnp
import numpy as np

import jaxplan
from jaxplan.agents import dqn
from jaxplan.agents.config import TrainConfig
from jaxplan.agents.networks import CONV_IMPLS, Conv, QNetwork
from jaxplan.agents.presets import PRESETS


def test_patch_convolution_matches_xla_convolution_with_one_parameter_tree():
    obs = jax.random.randint(jax.random.key(0), (2, 80, 80, 3), 0, 256).astype(jnp.uint8)
    xla, patches = QNetwork(9, conv_impl="xla"), QNetwork(9, conv_impl="patches")
    params = jax.jit(patches.init)(jax.random.key(1), obs)
    # The same tree, initialised alike: parameters from either path load into the other.
    chex.assert_trees_all_equal(params, jax.jit(xla.init)(jax.random.key(1), obs))
    np.testing.assert_allclose(jax.jit(patches.apply)(params, obs), jax.jit(xla.apply)(params, obs), atol=1e-4)
    grads_xla = jax.jit(jax.grad(lambda p: xla.apply(p, obs).sum()))(params)
    grads_patch = jax.jit(jax.grad(lambda p: patches.apply(p, obs).sum()))(params)
    chex.assert_trees_all_close(grads_patch, grads_xla, rtol=1e-3, atol=1e-3)


def test_every_conv_impl_matches_lax_conv_at_any_size():
    # 83 rows: (83 - 8) / 4 is not whole, so the rows past the last patch are cropped; stride 3 does not
    # divide 8, so that layer takes the strided-slice path even in "patches"; uint8 input with the 1/255 scale.
    for size, kernel, stride in ((83, 8, 4), (19, 4, 2), (30, 8, 3)):
        x = jax.random.randint(jax.random.key(size), (2, size, size + 2, 3), 0, 256).astype(jnp.uint8)
        params = jax.jit(Conv(5, kernel, stride).init)(jax.random.key(1), x)
        expected = jax.lax.conv_general_dilated(x.astype(jnp.float32) / 255, params["params"]["kernel"],
                                                (stride, stride), "VALID",
                                                dimension_numbers=("NHWC", "HWIO", "NHWC"))
        for impl in CONV_IMPLS:
            out = jax.jit(Conv(5, kernel, stride, impl, input_scale=1 / 255).apply)(params, x)
            np.testing.assert_allclose(out, expected, atol=1e-5, err_msg=impl)


def test_bfloat16_compute_keeps_float32_parameters_and_q_values():
    obs = jax.random.randint(jax.random.key(0), (2, 80, 80, 3), 0, 256).astype(jnp.uint8)
    full, mixed = QNetwork(9, conv_features=(8, 8, 8), hidden=16), QNetwork(9, conv_features=(8, 8, 8), hidden=16,
                                                                             dtype=jnp.bfloat16)
    params = jax.jit(full.init)(jax.random.key(1), obs)
    chex.assert_trees_all_equal(params, jax.jit(mixed.init)(jax.random.key(1), obs))  # one tree, float32
    assert all(leaf.dtype == jnp.float32 for leaf in jax.tree.leaves(params))
    q_full, q_mixed = jax.jit(full.apply)(params, obs), jax.jit(mixed.apply)(params, obs)
    assert q_mixed.dtype == jnp.float32
    # bfloat16 keeps 8 bits of mantissa: Q agrees to about 1% of its scale.
    np.testing.assert_allclose(q_mixed, q_full, atol=0.02 * float(jnp.abs(q_full).max()) + 1e-3)
    grads = jax.jit(jax.grad(lambda p: mixed.apply(p, obs).sum()))(params)
    assert all(leaf.dtype == jnp.float32 and bool(jnp.all(jnp.isfinite(leaf))) for leaf in jax.tree.leaves(grads))


def test_nature_torso_shapes_and_flat_mlp():
    obs = jnp.zeros((3, 80, 80, 3), jnp.uint8)
    params = jax.eval_shape(QNetwork(9).init, jax.random.key(0), obs)  # shapes only
    shapes = {k: v["kernel"].shape for k, v in params["params"].items()}
    assert shapes["conv_0"] == (8, 8, 3, 32) and shapes["conv_2"] == (3, 3, 64, 64)
    assert shapes["hidden"] == (6 * 6 * 64, 512) and shapes["q"] == (512, 9)
    flat = jax.eval_shape(QNetwork(4).init, jax.random.key(0), jnp.zeros((3, 7)))
    assert flat["params"]["mlp_0"]["kernel"].shape == (7, 256) and flat["params"]["q"]["kernel"].shape == (256, 4)


def test_dueling_head_centres_advantages():
    net = QNetwork(5, dueling=True, conv_features=(4, 4, 4), hidden=8)
    obs = jax.random.randint(jax.random.key(0), (4, 80, 80, 3), 0, 256).astype(jnp.uint8)
    params = jax.jit(net.init)(jax.random.key(1), obs)
    q = jax.jit(net.apply)(params, obs)
    value = jax.jit(lambda p, o: net.apply(p, o, method=lambda module, x: module(x).mean(-1)))(params, obs)
    assert q.shape == (4, 5)
    np.testing.assert_allclose(q.mean(-1), value, atol=1e-5)


def test_paper_replay_takes_the_docs_158_4_megabytes():
    config = TrainConfig(**PRESETS["paper"])
    trainer = dqn.make_train(config)
    state = jax.eval_shape(trainer.init, jax.random.key(0))  # shapes only, nothing allocated
    replay_bytes = sum(leaf.size * leaf.dtype.itemsize for leaf in jax.tree.leaves(state.replay.items))
    assert config.buffer_size == 200_000
    # 792 bytes a step with 8 obstacle slots, as docs/training.md says: 348 for the world (its mixture component
    # included), 444 for what the robot perceives of it (jaxplan.world.sensing: 252 of errors, 192 of tracks),
    # which the image is redrawn from.
    assert replay_bytes == 200_000 * 792 == 158.4e6
    sensed = sum(leaf.size * leaf.dtype.itemsize for leaf in jax.tree.leaves(state.replay.items["final_state"].sensing))
    assert sensed == 200_000 * 444
    assert 200_000 * 80 * 80 * 3 == 3.84e9  # what frames (and no next frames) would take


def test_mixed_configs_build():
    env, params = jaxplan.make("trap")
    trainer = dqn.make_train(dataclasses.replace(TrainConfig(), env="trap"))
    assert trainer.env_params.max_obstacles == params.max_obstacles
