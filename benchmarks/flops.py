"""FLOPs of the Q-network and of an env step, counted from the layer shapes (a multiply-add is 2).

One counter for every benchmark: `forward` for one observation, `backward` (twice the forward,
less the first layer's input gradient, which is never needed), and `per_env_step`, what a
learner spends on each env step it collects.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

if TYPE_CHECKING:  # annotations only: the profile also runs against a baseline checkout's jaxplan
    from jaxplan.agents.config import TrainConfig

KERNELS, STRIDES = (8, 4, 3), (4, 2, 1)  # the torso's, as jaxplan.agents.networks.QNetwork builds it


def layers(conv_features=(32, 64, 64), hidden: int = 512, image: int = 80, channels: int = 3,
           actions: int = 9) -> list[float]:
    """FLOPs of each layer of one forward pass of one observation."""
    size, inputs, counts = image, channels, []
    for features, kernel, stride in zip(conv_features, KERNELS, STRIDES):
        size = (size - kernel) // stride + 1
        counts.append(2.0 * size * size * features * kernel * kernel * inputs)
        inputs = features
    return counts + [2.0 * size * size * inputs * hidden, 2.0 * hidden * actions]


def forward(conv_features=(32, 64, 64), hidden: int = 512, **shape) -> float:
    return sum(layers(conv_features, hidden, **shape))


def backward(conv_features=(32, 64, 64), hidden: int = 512, **shape) -> float:
    counts = layers(conv_features, hidden, **shape)
    return 2 * sum(counts) - counts[0]


def per_env_step(config: TrainConfig, **shape) -> float:
    """The learner's FLOPs per env step collected: acting, plus its share of the updates.

    DQN: a forward to act; every env_steps_per_update steps, forward and backward on a batch and
    the bootstrap forwards on its next observations (two with Double DQN). PQN: a forward to act,
    a forward on each final observation for the Q(lambda) targets, and num_epochs forward and
    backward passes over each transition.
    """
    fwd = forward(config.conv_features, config.hidden, **shape)
    bwd = backward(config.conv_features, config.hidden, **shape)
    if config.algorithm == "pqn":
        return fwd + fwd + config.num_epochs * (fwd + bwd)
    bootstrap = 2 if config.double_dqn else 1
    return fwd + config.batch_size * (fwd + bwd + bootstrap * fwd) / config.env_steps_per_update
