"""Checks of jaxplan.training.distributed that need several devices or processes, run by tests/test_distributed.py
in subprocesses (XLA's forced host devices must be set before JAX starts). Prints one JSON line.

    python tests/distributed_checks.py equal ALGORITHM  # 1 device against 4, for dqn or pqn
    python tests/distributed_checks.py process PORT I   # process I of 2 joined on 127.0.0.1:PORT
"""

from __future__ import annotations

import hashlib
import json
import os
import sys

import jax
import numpy as np

# Tiny configs whose sizes split over 4 devices (envs and batches); SGD, so that sums taken in
# another order stay at rounding level (Adam divides by the root of tiny second moments, which
# magnifies rounding in the first steps).
CONFIGS = {
    "dqn": dict(num_envs=4, total_env_steps=192, log_every=64, checkpoint_every=64, learning_starts=32,
                buffer_size=128, batch_size=8, env_steps_per_update=4, optimizer="sgd", learning_rate=0.05,
                conv_features=(8, 8, 8), hidden=32, eval_episodes=0),
    # tests/test_distributed.py's CLI run has this config (TINY): they share compiled programs.
    "pqn": dict(algorithm="pqn", num_envs=4, rollout_steps=4, num_minibatches=2, num_epochs=2,
                total_env_steps=48, log_every=16, checkpoint_every=16, optimizer="sgd", learning_rate=0.05,
                conv_features=(8, 8, 8), hidden=32, eval_episodes=0),
}


def _train(config, devices: int):
    from jaxplan.agents import seed_keys
    from jaxplan.training import distributed

    mesh = distributed.make_mesh(devices)
    trainer = distributed.sharded_trainer(config, mesh)
    state = distributed.sharded_init(trainer, mesh, np.asarray(jax.random.key_data(seed_keys(config))))
    run = distributed.sharded_run(trainer, mesh, state, config.chunk_iterations, False)
    losses = []
    for first in range(0, config.iterations, config.chunk_iterations):
        state, metrics = run(state, np.int32(first), None)
        metrics = distributed.to_host(metrics)
        losses.append(metrics["loss"][metrics["updated"]].tolist())
    return state, metrics, losses


def equal(algorithm: str) -> dict:
    from jaxplan.agents.config import TrainConfig

    out = {}
    for name, fields in ((algorithm, CONFIGS[algorithm]),):
        config = TrainConfig(**fields)
        one, one_metrics, one_losses = _train(config, 1)
        four, four_metrics, four_losses = _train(config, 4)
        params = [(np.asarray(a), np.asarray(b)) for a, b in zip(jax.tree.leaves(one.params),
                                                                  jax.tree.leaves(four.params))]
        out[name] = {
            "param_diff": max(float(np.max(np.abs(a - b))) for a, b in params),
            "param_scale": max(float(np.max(np.abs(a))) for a, _ in params),
            "loss_one": one_losses, "loss_four": four_losses,
            "episodes_equal": bool(np.array_equal(one_metrics["episodes"], four_metrics["episodes"])),
            "obs_equal": bool(np.array_equal(np.asarray(one.obs), np.asarray(four.obs))),
            "obs_spec": str(four.obs.sharding.spec), "obs_shard_shapes": sorted(
                {tuple(s.data.shape) for s in four.obs.addressable_shards}),
            "obs_devices": len(four.obs.sharding.device_set),
            "params_replicated": all(leaf.sharding.is_fully_replicated for leaf in jax.tree.leaves(four.params)),
            "updates": int(np.asarray(four.updates)[0]),
        }
    return out


def process(port: int, index: int) -> dict:
    from jaxplan.agents.config import TrainConfig
    from jaxplan.training import checkpoint, distributed

    distributed.initialize(f"127.0.0.1:{port}", 2, index)
    config = TrainConfig(**CONFIGS["pqn"])
    state, metrics, losses = _train(config, None)
    run_dir = os.environ["JAXPLAN_CHECK_DIR"]
    checkpoint.save(os.path.join(run_dir, "checkpoints"), config.total_env_steps, state,
                    {"iteration": config.iterations})
    params = distributed.to_host(state.params)
    digest = hashlib.sha256(b"".join(np.ascontiguousarray(leaf).tobytes() for leaf in jax.tree.leaves(params)))
    return {"process": index, "devices": jax.device_count(), "local_devices": jax.local_device_count(),
            "obs_devices": len(state.obs.sharding.device_set), "digest": digest.hexdigest(), "losses": losses}


if __name__ == "__main__":
    command = sys.argv[1]
    result = equal(sys.argv[2]) if command == "equal" else process(int(sys.argv[2]), int(sys.argv[3]))
    print(json.dumps(result))
