"""Q-networks: the paper's three conv and two dense layers, or an MLP for flat observations."""

from __future__ import annotations

from collections.abc import Sequence

import jax
import jax.numpy as jnp
from flax import linen as nn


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


class PatchConv(nn.Module):
    """A VALID convolution computed as patches times weights: on CPU, XLA runs this
    network's matrix products about twice as fast as its own convolution (see benchmarks)."""

    features: int
    kernel: int
    stride: int

    @nn.compact
    def __call__(self, x: jax.Array) -> jax.Array:
        channels = x.shape[-1]
        weight = self.param("kernel", nn.initializers.lecun_normal(), (self.kernel, self.kernel, channels,
                                                                        self.features))
        bias = self.param("bias", nn.initializers.zeros, (self.features,))
        patches = extract_patches(x, self.kernel, self.stride)
        # Patch order is (i, j, c): the same as the kernel's flattened (kh, kw, cin).
        return patches @ weight.reshape(-1, self.features) + bias


class QNetwork(nn.Module):
    """Q values (B, num_actions) for observations (B, ...).

    Images (uint8, rank 3 per example) go through conv_features / kernels / strides
    convolutions (the Nature-DQN torso by default) and a hidden dense layer; flat
    observations (rank 1) through an MLP of mlp_features. uint8 input is scaled to [0, 1]
    inside, so buffers keep bytes.
    """

    num_actions: int
    conv_features: Sequence[int] = (32, 64, 64)
    kernels: Sequence[int] = (8, 4, 3)
    strides: Sequence[int] = (4, 2, 1)
    hidden: int = 512
    mlp_features: Sequence[int] = (256, 256)
    dueling: bool = False
    conv_impl: str = "patches"  # "patches" (fast on CPU) or "xla" (lax.conv; use on GPU/TPU)

    @nn.compact
    def __call__(self, obs: jax.Array) -> jax.Array:
        x = obs.astype(jnp.float32)
        if jnp.issubdtype(obs.dtype, jnp.integer):
            x = x / 255.0
        if x.ndim == 4:
            for features, kernel, stride in zip(self.conv_features, self.kernels, self.strides):
                if self.conv_impl == "patches":
                    x = PatchConv(features, kernel, stride)(x)
                else:
                    x = nn.Conv(features, (kernel, kernel), (stride, stride), padding="VALID")(x)
                x = nn.relu(x)
            x = nn.relu(nn.Dense(self.hidden)(x.reshape(x.shape[0], -1)))
        elif x.ndim == 2:
            for features in self.mlp_features:
                x = nn.relu(nn.Dense(features)(x))
        else:
            raise ValueError(f"QNetwork takes (B, H, W, C) images or (B, D) vectors, got shape {obs.shape}")
        if not self.dueling:
            return nn.Dense(self.num_actions)(x)
        value = nn.Dense(1)(x)
        advantage = nn.Dense(self.num_actions)(x)
        return value + advantage - advantage.mean(-1, keepdims=True)
