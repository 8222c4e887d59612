"""Samples per second of the Q-network's update and acting forward: each JAX implementation against PyTorch.

Run: `make bench-update` (or `python benchmarks/update_throughput.py --quick`). The update is
forward + backward + Adam of the Nature torso on 80x80x3 uint8 frames (a squared TD-style loss
on one action per sample); the acting pass is the forward alone. Every row is timed the same
way (a warm-up, then `REPEATS` timed calls, the median) in one run, and carries its achieved
GFLOP/s counted from the layer shapes. Writes benchmarks/results/update_throughput.json (a list
`rows`, with the machine, versions and commit).
"""

from __future__ import annotations

import argparse
import os
import sys

import jax
import jax.numpy as jnp
import numpy as np
import optax

sys.path.insert(0, os.path.dirname(__file__))
import flops  # noqa: E402
from timing import REPEATS, median_seconds, write_record  # noqa: E402

from jaxplan.agents.networks import QNetwork  # noqa: E402

ACTIONS = 9
TRAIN_BATCHES = (32, 128, 512)
ACT_BATCHES = (16, 64, 256, 1024)


def _time(fn, args: tuple, repeats: int) -> float:
    """Median seconds of `fn(*args)` after one warm-up call, JAX results waited for."""
    jax.block_until_ready(fn(*args))
    return median_seconds(lambda: jax.block_until_ready(fn(*args)), repeats)[0]


def _frames(batch: int) -> np.ndarray:
    return np.random.default_rng(batch).integers(0, 256, (batch, 80, 80, 3), dtype=np.uint8)


def jax_rows(impl: str, dtype: str, repeats: int, train_batches, act_batches) -> list[dict]:
    network = QNetwork(ACTIONS, conv_impl=impl, dtype=jnp.dtype(dtype))
    params = network.init(jax.random.key(0), jnp.zeros((1, 80, 80, 3), jnp.uint8))
    optimizer = optax.adam(1e-4)

    @jax.jit
    def update(params, opt_state, obs, actions, targets):
        def loss(p):
            q = network.apply(p, obs)
            return jnp.mean((jnp.take_along_axis(q, actions[:, None], 1)[:, 0] - targets) ** 2)

        grads = jax.grad(loss)(params)
        with jax.numpy_dtype_promotion("standard"):
            updates, opt_state = optimizer.update(grads, opt_state, params)
        return optax.apply_updates(params, updates), opt_state

    act = jax.jit(lambda p, obs: jnp.argmax(network.apply(p, obs), -1))
    rows = []
    for batch in train_batches:
        args = (params, optimizer.init(params), jnp.asarray(_frames(batch)),
                jnp.asarray(np.arange(batch) % ACTIONS, jnp.int32), jnp.ones(batch, jnp.float32))
        rows.append(_row("jax", impl, dtype, "train", batch, _time(update, args, repeats)))
    for batch in act_batches:
        rows.append(_row("jax", impl, dtype, "act", batch, _time(act, (params, jnp.asarray(_frames(batch))), repeats)))
    return rows


def torch_rows(repeats: int, train_batches, act_batches) -> list[dict]:
    import torch
    from torch_dqn import nature_network

    def update(net, optimizer, obs, actions, targets, bf16):
        with torch.autocast("cpu", dtype=torch.bfloat16, enabled=bf16):
            q = net(obs.float() / 255.0)
            loss = ((q.gather(1, actions[:, None])[:, 0].float() - targets) ** 2).mean()
        optimizer.zero_grad()
        loss.backward()
        optimizer.step()

    def act(net, obs, bf16):
        with torch.no_grad(), torch.autocast("cpu", dtype=torch.bfloat16, enabled=bf16):
            return net(obs.float() / 255.0).argmax(1)

    rows = []
    for dtype in ("float32", "bfloat16"):
        bf16 = dtype == "bfloat16"  # the best a PyTorch user gets here: autocast and channels_last
        layout = torch.channels_last if bf16 else torch.contiguous_format
        net = nature_network(ACTIONS).to(memory_format=layout)
        optimizer = torch.optim.Adam(net.parameters(), lr=1e-4)
        frames = lambda b, layout=layout: torch.from_numpy(_frames(b)).permute(0, 3, 1, 2).contiguous(  # noqa: E731
            memory_format=layout)
        for batch in train_batches:
            args = (net, optimizer, frames(batch), torch.arange(batch) % ACTIONS, torch.ones(batch), bf16)
            rows.append(_row("torch", "oneDNN", dtype, "train", batch, _time(update, args, repeats)))
        for batch in act_batches:
            rows.append(_row("torch", "oneDNN", dtype, "act", batch, _time(act, (net, frames(batch), bf16),
                                                                          repeats)))
    return rows


def _row(framework: str, impl: str, dtype: str, kind: str, batch: int, seconds: float) -> dict:
    work = (flops.forward() + flops.backward() if kind == "train" else flops.forward()) * batch
    return {"framework": framework, "impl": impl, "dtype": dtype, "pass": kind, "batch": batch,
            "seconds": seconds, "samples_per_s": batch / seconds, "gflop_per_s": work / seconds / 1e9}


def matmul_rates(repeats: int) -> dict:
    """Measured GFLOP/s of a 2048^3 matrix product, float32 and bfloat16 in with float32 out."""
    rates = {}
    for name, dtype in (("float32", jnp.float32), ("bfloat16", jnp.bfloat16)):
        a = jax.random.normal(jax.random.key(0), (2048, 2048)).astype(dtype)
        product = jax.jit(lambda x: jax.lax.dot(x, x, preferred_element_type=jnp.float32))
        rates[name] = 2 * 2048**3 / _time(product, (a,), repeats) / 1e9
    return rates


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="batch 32 and 64 only, 2 repeats (a smoke run)")
    parser.add_argument("--jax", default="patches:float32,patches:bfloat16,strided:float32,xla:float32,xla:bfloat16",
                        help="JAX conv implementations and compute dtypes to time, impl:dtype,...")
    parser.add_argument("--out", default="benchmarks/results/update_throughput.json")
    args = parser.parse_args()
    repeats = 2 if args.quick else REPEATS
    train_batches, act_batches = ((32,), (64,)) if args.quick else (TRAIN_BATCHES, ACT_BATCHES)
    rows = []
    for variant in args.jax.split(","):
        impl, dtype = variant.split(":")
        new = jax_rows(impl, dtype, repeats, train_batches, act_batches)
        print(f"jax {impl} {dtype}: " + ", ".join(f"{r['pass']} {r['batch']}: {r['samples_per_s']:,.0f}/s"
                                                   for r in new), flush=True)
        rows += new
    try:
        rows += torch_rows(repeats, train_batches, act_batches)
    except ImportError as error:
        print(f"PyTorch rows skipped: {error}")
    from studies import report

    write_record(args.out, "make bench-update", args.quick, repeats, report.update_throughput,
                 matmul_gflop_per_s=matmul_rates(repeats),
                 train_flops_per_sample=flops.forward() + flops.backward(),
                 act_flops_per_sample=flops.forward(), rows=rows)

if __name__ == "__main__":
    main()
