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


def space_to_depth(x: jax.Array, block: int) -> jax.Array:
    """(B, H, W, C) -> (B, H / block, W / block, block * block * C), each block's pixels as channels."""
    batch, height, width, channels = x.shape
    x = x.reshape(batch, height // block, block, width // block, block, channels)
    return x.transpose(0, 1, 3, 2, 4, 5).reshape(batch, height // block, width // block, block * block * channels)


class PatchConv(nn.Module):
    """A VALID convolution computed as patches times weights: on CPU, XLA runs this
    network's matrix products about twice as fast as its own convolution (see benchmarks).

    Where the stride divides the kernel, the input is first rearranged by space-to-depth, so
    the patches of the 8x8 stride-4 layer are 2x2 stride-1 patches of a (20, 20, 48) image:
    4 slices of contiguous memory instead of 64 strided ones. `input_scale` multiplies the
    result instead of the input, so uint8 frames stay bytes until the product (and the
    patches move a quarter of the memory). The kernel keeps the shape of `lax.conv`'s
    (kh, kw, cin, cout) whatever the path.
    """

    features: int
    kernel: int
    stride: int
    input_scale: float = 1.0
    use_space_to_depth: bool = True  # False: strided slices only (the earlier path, kept for benchmarks)

    @nn.compact
    def __call__(self, x: jax.Array) -> jax.Array:
        channels = x.shape[-1]
        weight = self.param("kernel", nn.initializers.lecun_normal(), (self.kernel, self.kernel, channels,
                                                                        self.features))
        bias = self.param("bias", nn.initializers.zeros, (self.features,))
        k, s = self.kernel, self.stride
        if self.use_space_to_depth and s > 1 and k % s == 0:
            out_h, out_w = (x.shape[1] - k) // s + 1, (x.shape[2] - k) // s + 1
            x = space_to_depth(x[:, :s * (out_h - 1) + k, :s * (out_w - 1) + k], s)  # rows past the last patch
            # Kernel index i = s * a + u becomes patch row a and depth block u, as space_to_depth orders them.
            weight = weight.reshape(k // s, s, k // s, s, channels, self.features).transpose(0, 2, 1, 3, 4, 5)
            k, s = k // s, 1
        patches = extract_patches(x, k, s)
        # Patch order is (i, j, c): the same as the kernel's flattened (kh, kw, cin).
        out = patches.astype(weight.dtype) @ weight.reshape(-1, self.features)
        return (out * self.input_scale if self.input_scale != 1.0 else out) + bias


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
    conv_impl: str = "patches"  # "patches" (fast on CPU), "xla" (lax.conv; use on GPU/TPU), "strided" (benchmarks)

    @nn.compact
    def __call__(self, obs: jax.Array) -> jax.Array:
        scale = 1 / 255.0 if jnp.issubdtype(obs.dtype, jnp.integer) else 1.0
        # Layers are named, not numbered by type, so every conv_impl has the same parameter tree and a
        # checkpoint restores into whichever path evaluates it.
        if obs.ndim == 4 and self.conv_impl in ("patches", "strided"):
            x = obs  # the first PatchConv scales its product, so its patches stay uint8
            for index, (features, kernel, stride) in enumerate(zip(self.conv_features, self.kernels, self.strides)):
                x = nn.relu(PatchConv(features, kernel, stride, input_scale=scale if index == 0 else 1.0,
                                      use_space_to_depth=self.conv_impl == "patches", name=f"conv_{index}")(x))
            x = nn.relu(nn.Dense(self.hidden, name="hidden")(x.reshape(x.shape[0], -1)))
        elif obs.ndim == 4:
            x = obs.astype(jnp.float32) * scale
            for index, (features, kernel, stride) in enumerate(zip(self.conv_features, self.kernels, self.strides)):
                x = nn.Conv(features, (kernel, kernel), (stride, stride), padding="VALID", name=f"conv_{index}")(x)
                x = nn.relu(x)
            x = nn.relu(nn.Dense(self.hidden, name="hidden")(x.reshape(x.shape[0], -1)))
        elif obs.ndim == 2:
            x = obs.astype(jnp.float32) * scale
            for index, features in enumerate(self.mlp_features):
                x = nn.relu(nn.Dense(features, name=f"mlp_{index}")(x))
        else:
            raise ValueError(f"QNetwork takes (B, H, W, C) images or (B, D) vectors, got shape {obs.shape}")
        if not self.dueling:
            return nn.Dense(self.num_actions, name="q")(x)
        value = nn.Dense(1, name="value")(x)
        advantage = nn.Dense(self.num_actions, name="advantage")(x)
        return value + advantage - advantage.mean(-1, keepdims=True)
