"""Q-networks: the paper's three conv and two dense layers, or an MLP for flat observations."""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import jax
import jax.numpy as jnp
from flax import linen as nn

CONV_IMPLS = ("patches", "strided", "xla")
"""How `Conv` computes: patches times weights with space-to-depth, the same by strided slices
only (the earlier path, kept for benchmarks), or XLA's own convolution (`lax.conv`)."""


def extract_patches(x: jax.Array, kernel: int, stride: int) -> jax.Array:
    """(B, H, W, C) -> (B, H', W', kernel * kernel * C) valid patches, by strided slices.

    Slices (not a convolution) so that autodiff's transpose is pads and adds, and the
    convolution's gradients stay matrix products.
    """
    _, height, width, _ = x.shape
    out_h, out_w = (height - kernel) // stride + 1, (width - kernel) // stride + 1
    slices = [
        jax.lax.slice(x, (0, i, j, 0), (x.shape[0], i + stride * (out_h - 1) + 1, j + stride * (out_w - 1) + 1,
                                        x.shape[3]), (1, stride, stride, 1))
        for i in range(kernel) for j in range(kernel)
    ]
    return jnp.concatenate(slices, axis=-1)


def space_to_depth(x: jax.Array, block: int) -> jax.Array:
    """(B, H, W, C) -> (B, H / block, W / block, block * block * C), each block's pixels as channels."""
    batch, height, width, channels = x.shape
    x = x.reshape(batch, height // block, block, width // block, block, channels)
    return x.transpose(0, 1, 3, 2, 4, 5).reshape(batch, height // block, width // block, block * block * channels)


def _product(x: jax.Array, weight: jax.Array, dtype: Any) -> jax.Array:
    """x @ weight with both in `dtype` and a float32 result: float32 accumulation whatever `dtype`."""
    return jnp.dot(x.astype(dtype), weight.astype(dtype), preferred_element_type=jnp.float32)


class Conv(nn.Module):
    """A VALID convolution with float32 parameters, computed in `dtype`, accumulated in float32.

    `impl` "patches": patches times weights. On CPU XLA runs this network's matrix products
    faster than its own convolution; where the stride divides the kernel, the input is first
    rearranged by space-to-depth, so the 8x8 stride-4 layer's patches are the 2x2 stride-1
    patches of a (20, 20, 48) image: 4 slices of contiguous memory instead of 64 strided
    ones. "strided": the same without space-to-depth. "xla": `lax.conv`. `input_scale`
    multiplies the result instead of the input, so uint8 frames stay bytes until the product.
    Every impl has the kernel of `lax.conv`, (kh, kw, cin, cout), so they share parameters.
    """

    features: int
    kernel: int
    stride: int
    impl: str = "patches"
    dtype: Any = jnp.float32
    input_scale: float = 1.0

    @nn.compact
    def __call__(self, x: jax.Array) -> jax.Array:
        channels = x.shape[-1]
        weight = self.param("kernel", nn.initializers.lecun_normal(), (self.kernel, self.kernel, channels,
                                                                        self.features))
        bias = self.param("bias", nn.initializers.zeros, (self.features,))
        k, s = self.kernel, self.stride
        if self.impl == "xla":
            out = jax.lax.conv_general_dilated(x.astype(self.dtype), weight.astype(self.dtype), (s, s), "VALID",
                                               dimension_numbers=("NHWC", "HWIO", "NHWC"),
                                               preferred_element_type=jnp.float32)
        else:
            if self.impl == "patches" and s > 1 and k % s == 0:
                out_h, out_w = (x.shape[1] - k) // s + 1, (x.shape[2] - k) // s + 1
                x = space_to_depth(x[:, :s * (out_h - 1) + k, :s * (out_w - 1) + k], s)  # rows past the last patch
                # Kernel index i = s * a + u becomes patch row a and depth block u, as space_to_depth orders them.
                weight = weight.reshape(k // s, s, k // s, s, channels, self.features).transpose(0, 2, 1, 3, 4, 5)
                k, s = k // s, 1
            # Patch order is (i, j, c): the same as the kernel's flattened (kh, kw, cin).
            out = _product(extract_patches(x, k, s), weight.reshape(-1, self.features), self.dtype)
        return (out * self.input_scale if self.input_scale != 1.0 else out) + bias


class Dense(nn.Module):
    """A dense layer with float32 parameters, computed in `dtype`, accumulated in float32
    (flax's `nn.Dense` would add its bias in `dtype`); initialised as `nn.Dense`."""

    features: int
    dtype: Any = jnp.float32

    @nn.compact
    def __call__(self, x: jax.Array) -> jax.Array:
        kernel = self.param("kernel", nn.initializers.lecun_normal(), (x.shape[-1], self.features))
        bias = self.param("bias", nn.initializers.zeros, (self.features,))
        return _product(x, kernel, self.dtype) + bias


class QNetwork(nn.Module):
    """Q values (B, num_actions), float32, for observations (B, ...).

    Images (uint8, rank 3 per example) go through conv_features / kernels / strides
    convolutions (the Nature-DQN torso by default) and a hidden dense layer; flat
    observations (rank 1) through an MLP of mlp_features. uint8 input is scaled to [0, 1]
    inside, so buffers keep bytes. `dtype` is the compute dtype of the torso (bfloat16 for
    mixed precision): parameters, the Q head, Q values and so the loss stay float32, and
    every product accumulates in float32.
    """

    num_actions: int
    conv_features: Sequence[int] = (32, 64, 64)
    kernels: Sequence[int] = (8, 4, 3)
    strides: Sequence[int] = (4, 2, 1)
    hidden: int = 512
    mlp_features: Sequence[int] = (256, 256)
    dueling: bool = False
    layer_norm: bool = False  # LayerNorm (float32) after every hidden layer, before its ReLU: PQN's network
    conv_impl: str = "patches"  # one of CONV_IMPLS: "patches" (fast on CPU), "xla" (lax.conv; GPU/TPU)
    dtype: Any = jnp.float32  # compute dtype of the torso

    @nn.compact
    def __call__(self, obs: jax.Array) -> jax.Array:
        if self.conv_impl not in CONV_IMPLS:
            raise ValueError(f"QNetwork.conv_impl must be one of {CONV_IMPLS}, got {self.conv_impl!r}")
        scale = 1 / 255.0 if jnp.issubdtype(obs.dtype, jnp.integer) else 1.0
        # Activations pass between layers in the compute dtype. Layers are named, not numbered by type,
        # so every conv_impl and dtype has the same parameter tree and a checkpoint restores into any.
        if obs.ndim == 4:
            x = obs  # the first layer scales its product, so its patches stay uint8
            for index, (features, kernel, stride) in enumerate(zip(self.conv_features, self.kernels, self.strides)):
                x = Conv(features, kernel, stride, self.conv_impl, self.dtype, scale if index == 0 else 1.0,
                         name=f"conv_{index}")(x)
                x = nn.relu(self._norm(f"conv_{index}_norm", x)).astype(self.dtype)
            x = Dense(self.hidden, self.dtype, name="hidden")(x.reshape(x.shape[0], -1))
            x = nn.relu(self._norm("hidden_norm", x))
        elif obs.ndim == 2:
            x = obs.astype(jnp.float32) * scale
            for index, features in enumerate(self.mlp_features):
                x = nn.relu(self._norm(f"mlp_{index}_norm", Dense(features, self.dtype, name=f"mlp_{index}")(x)))
        else:
            raise ValueError(f"QNetwork takes (B, H, W, C) images or (B, D) vectors, got shape {obs.shape}")
        if not self.dueling:
            return Dense(self.num_actions, name="q")(x)
        value = Dense(1, name="value")(x)
        advantage = Dense(self.num_actions, name="advantage")(x)
        return value + advantage - advantage.mean(-1, keepdims=True)

    def _norm(self, name: str, x: jax.Array) -> jax.Array:
        """LayerNorm over the last axis (a conv layer's channels, per pixel) in float32, if asked for."""
        return nn.LayerNorm(dtype=jnp.float32, name=name)(x) if self.layer_norm else x
