"""The small torso's forward and forward+backward at PQN's minibatch: jaxplan's `patches` path against the same
network with its convolutions through the oneDNN prototype, in one process; each conv's output and gradients
checked against `lax.conv` first. Writes result.json beside this file.

    bash studies/learner_speed/onednn_prototype/build.sh
    python studies/learner_speed/onednn_prototype/compare.py
"""

from __future__ import annotations

import json
import os
import statistics
import sys
import time

import jax
import jax.numpy as jnp
import numpy as np
from flax import linen as nn

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, HERE)
sys.path.insert(0, os.path.dirname(os.path.dirname(HERE)))
from dnnl_conv import conv  # noqa: E402

from jaxplan import provenance  # noqa: E402
from jaxplan.agents.networks import QNetwork  # noqa: E402

FEATURES, HIDDEN, KERNELS, STRIDES = (16, 32, 32), 256, (8, 4, 3), (4, 2, 1)
REPEATS, STEPS = 7, 8


class OneDNNTorso(nn.Module):
    """QNetwork's small torso with LayerNorm, its convolutions through the prototype (the same layers and norms)."""

    @nn.compact
    def __call__(self, obs):
        x = obs.astype(jnp.float32) / 255.0
        for index, (features, kernel, stride) in enumerate(zip(FEATURES, KERNELS, STRIDES)):
            weight = self.param(f"w{index}", nn.initializers.lecun_normal(), (kernel, kernel, x.shape[-1], features))
            bias = self.param(f"b{index}", nn.initializers.zeros, (features,))
            x = jax.nn.relu(nn.LayerNorm()(conv(x, weight, stride) + bias))
        x = jax.nn.relu(nn.LayerNorm()(nn.Dense(HIDDEN)(x.reshape(x.shape[0], -1))))
        return nn.Dense(9)(x)


def seconds(fn, *args) -> float:
    compiled = jax.jit(fn).lower(*args).compile()
    jax.block_until_ready(compiled(*args))
    samples = []
    for _ in range(REPEATS):
        start = time.perf_counter()
        jax.block_until_ready(compiled(*args))
        samples.append(time.perf_counter() - start)
    return statistics.median(samples)


def check_layers(rng) -> list[dict]:
    out = []
    for shape, features, kernel, stride in [((4, 80, 80, 3), 16, 8, 4), ((4, 19, 19, 16), 32, 4, 2),
                                            ((4, 8, 8, 32), 32, 3, 1)]:
        x = jnp.asarray(rng.normal(size=shape), jnp.float32)
        w = jnp.asarray(rng.normal(size=(kernel, kernel, shape[-1], features)) * 0.1, jnp.float32)

        def reference(x, w, stride=stride):
            return jax.lax.conv_general_dilated(x, w, (stride, stride), "VALID",
                                                dimension_numbers=("NHWC", "HWIO", "NHWC"))

        r = jnp.asarray(rng.normal(size=reference(x, w).shape), jnp.float32)
        want = jax.grad(lambda x, w, r=r: jnp.sum(reference(x, w) * r), argnums=(0, 1))(x, w)
        got = jax.jit(jax.grad(lambda x, w, r=r, s=stride: jnp.sum(conv(x, w, s) * r), argnums=(0, 1)))(x, w)
        error = {"output": float(jnp.max(jnp.abs(reference(x, w) - jax.jit(conv, static_argnums=2)(x, w, stride)))),
                 "input_gradient": float(jnp.max(jnp.abs(want[0] - got[0]))),
                 "weight_gradient_relative": float(jnp.max(jnp.abs(want[1] - got[1])) / jnp.max(jnp.abs(want[1])))}
        out.append({"input": list(shape), "kernel": kernel, "stride": stride, "features": features, **error})
    return out


def main() -> None:
    rng = np.random.default_rng(0)
    layers = check_layers(rng)
    rows = []
    for batch in (32,):
        obs = jnp.asarray(rng.integers(0, 2, (STEPS, batch, 80, 80, 3)) * 255, jnp.uint8)
        actions, targets = jnp.zeros((STEPS, batch), jnp.int32), jnp.ones((STEPS, batch))
        for name, net in (("patches", QNetwork(9, conv_features=FEATURES, hidden=HIDDEN, layer_norm=True)),
                          ("onednn", OneDNNTorso())):
            params = net.init(jax.random.key(0), obs[0, :1])

            def loss(p, o, a, g, net=net):
                return jnp.mean((jnp.take_along_axis(net.apply(p, o), a[:, None], -1)[:, 0] - g) ** 2)

            def train(p, obs, actions, targets, loss=loss):
                def body(p, minibatch):
                    grads = jax.grad(loss)(p, *minibatch)
                    return jax.tree.map(lambda a, b: a + 1e-12 * b, p, grads), None
                return jax.lax.scan(body, p, (obs, actions, targets))[0]

            def act(p, obs, net=net):
                return jax.lax.map(lambda o: net.apply(p, o), obs)

            train_s = seconds(train, params, obs, actions, targets) / STEPS
            act_s = seconds(act, params, obs) / STEPS
            rows.append({"impl": name, "batch": batch, "train_samples_per_s": batch / train_s,
                         "act_samples_per_s": batch / act_s})
            print(rows[-1], flush=True)
    record = {"provenance": provenance.provenance(), "command": "python studies/learner_speed/onednn_prototype/"
              "compare.py", "repeats": REPEATS, "statistic": "median", "torso": {"conv_features": FEATURES,
              "hidden": HIDDEN, "layer_norm": True}, "layers": layers, "rows": rows}
    with open(os.path.join(HERE, "result.json"), "w") as f:
        json.dump(record, f, indent=1)


if __name__ == "__main__":
    main()
