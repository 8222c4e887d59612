"""Where each learner's time goes: every phase of an env step timed as its own compiled program.

Run: `make bench-profile` (or `python benchmarks/learner_profile.py --quick`). For DQN and PQN,
the small and the Nature torso, on crossing and on the mixture recipe's env, each phase of the
learner's work is one jitted program run on the inputs a real run gives it (a state after a
warm-up chunk and a rollout collected from it), the median of `REPEATS` timings kept:

- env dynamics: the vectorised `env.step` with the sensor switched off (the transition, the
  sensing model, the auto-reset);
- sensor: the image of every env's state;
- acting forward: the Q-network on every env's observation, and the epsilon-greedy choice;
- PQN's bootstrap: the Q values of the states the rollout's steps led to (`pqn.bootstrap_values`:
  one forward after the rollout, plus a render and forward per block of truncated steps) and the
  Q(lambda) recursion;
- sampling and gathering: PQN's shuffles and minibatch gathers; DQN's replay sampling, the
  regeneration of its observations from stored states (state replay renders them) and the n-step
  returns;
- forward and backward: the loss's value and gradient (DQN's includes the target network's and
  double DQN's forwards);
- optimiser: the gradient transformation, the parameter update, DQN's target update.

Each phase is charged per env step (PQN: a rollout's phases over rollout_steps x num_envs; DQN:
a learn step's phases over the env steps between learn steps) and reported as its share of the
whole learner's time per env step (`trainer.run` over whole chunks, timed the same way); the
phases' sum is checked against the whole. Network phases also give their achieved GFLOP/s
(`benchmarks/flops.py`'s counts). Writes benchmarks/results/learner_profile.json.
"""

from __future__ import annotations

import argparse
import dataclasses
import functools
import os
import statistics
import sys

import jax
import jax.numpy as jnp

sys.path.insert(0, os.path.dirname(__file__))
import flops  # noqa: E402
from timing import REPEATS, median_seconds, write_record  # noqa: E402

from jaxplan.agents import common, dqn, losses, make_train, pqn  # noqa: E402

try:
    from jaxplan.agents.config import TrainConfig
    from jaxplan.agents.presets import PRESETS
except ImportError:  # 4bb3db5's layout, so the same script profiles the baseline (PYTHONPATH=its checkout)
    from jaxplan.config import PRESETS, TrainConfig

SMALL, NATURE = dict(conv_features=(16, 32, 32), hidden=256), dict(conv_features=(32, 64, 64), hidden=512)
TORSOS = {"small": SMALL, "nature": NATURE}


def configs(quick: bool, algorithms: tuple[str, ...] = ("pqn", "dqn")) -> list[tuple[str, str, str, TrainConfig]]:
    """(algorithm, torso, env, config): the pqn and default presets, and the mixture recipes' envs."""
    out = []
    for algorithm, crossing, mixture in (("pqn", PRESETS["pqn"], PRESETS["mixture-pqn"]),
                                         ("dqn", PRESETS["default"], dict(PRESETS["mixture"]))):
        for env_name, preset in (("crossing", crossing), ("mixture", mixture)):
            for torso in ("small", "nature"):
                fields = dict(preset, **TORSOS[torso])
                if env_name == "mixture" and algorithm == "dqn":
                    fields["env_overrides"] = PRESETS["mixture-pqn"]["env_overrides"]  # the same images
                config = TrainConfig(**{**fields, "eval_episodes": 0})
                if algorithm in algorithms:
                    out.append((algorithm, torso, env_name, config))
    return out[:2] if quick else out


def _no_sensor(state, params):
    """A one-byte stand-in, so the step's other work stays and no image is drawn."""
    return jnp.zeros((1,), jnp.uint8) + state.time.astype(jnp.uint8)


def _timed(fn, *args):
    """`fn` compiled for `args` and run once: a call to time later (`_round_robin`)."""
    compiled = jax.jit(fn).lower(*args).compile()
    jax.block_until_ready(compiled(*args))
    return lambda: jax.block_until_ready(compiled(*args))


def _round_robin(programs: dict, repeats: int) -> dict[str, float]:
    """The median seconds of each program, timed in turn `repeats` times round: a machine that slows down or
    speeds up during the measurement (a shared host) moves every program alike, not the last ones."""
    samples = {name: [] for name in programs}
    for _ in range(repeats):
        for name, call in programs.items():
            samples[name].append(median_seconds(call, 1)[0])
    return {name: statistics.median(times) for name, times in samples.items()}


def _env_phases(trainer, state, steps: int) -> tuple[dict, jax.Array]:
    """Programs of `steps` vectorised env steps without the sensor and of `steps` images of every env; the images."""
    env, params, num_envs = trainer.env, trainer.env_params, trainer.config.num_envs
    blind = dataclasses.replace(env, sensor=_no_sensor)
    actions = jnp.zeros(num_envs, jnp.int32)

    def dynamics(key, env_state):
        def body(env_state, key):
            _, env_state, *_ = jax.vmap(blind.step, in_axes=(0, 0, 0, None))(
                jax.random.split(key, num_envs), env_state, actions, params)
            return env_state, None
        return jax.lax.scan(body, env_state, jax.random.split(key, steps))[0]

    def sensor(env_state):
        def body(env_state, _):
            obs = jax.vmap(env.observe, in_axes=(0, None))(env_state, params)
            # Nudge the robot so no two images are of the same state (and none is hoisted out of the loop).
            return env_state.replace(robot_pos=env_state.robot_pos + 1e-3), obs
        return jax.lax.scan(body, env_state, None, steps)[1]

    phases = {"env_dynamics": _timed(dynamics, jax.random.key(0), state.env_state),
              "sensor": _timed(sensor, state.env_state)}
    return phases, jax.jit(sensor)(state.env_state)


def _acting(trainer, params, observations):
    """A program of the acting forward and choice on each of `observations` (steps, num_envs, ...) in turn."""
    def act(params, observations, key):
        def body(key, obs):
            key, key_act = jax.random.split(key)
            return key, common.epsilon_greedy(key_act, trainer.network.apply(params, obs), jnp.float32(0.1))
        return jax.lax.scan(body, key, observations)[1]
    return _timed(act, params, observations, jax.random.key(1))


def _gradient_phases(trainer, params, opt_state, batches, loss_fn) -> dict:
    """Programs of a value-and-gradient of `loss_fn` on each of `batches` (stacked on a leading axis) in turn,
    and of as many optimiser steps."""
    def forward_backward(params, batches):
        def body(params, batch):
            (_, _), grads = jax.value_and_grad(loss_fn, has_aux=True)(params, batch)
            # Feed a trace of the gradient back, as a learner's steps depend on each other; one tiny add.
            return jax.tree.map(lambda p, g: p + 1e-12 * g, params, grads), None
        return jax.lax.scan(body, params, batches)[0]

    count = jax.tree.leaves(batches)[0].shape[0]
    grads = jax.grad(lambda p: loss_fn(p, jax.tree.map(lambda x: x[0], batches))[0])(params)

    def optimise(params, opt_state, grads):
        def body(carry, _):
            params, opt_state = carry
            return common.apply_gradients(trainer.optimizer, grads, opt_state, params, jnp.float32(1e-4)), None
        return jax.lax.scan(body, (params, opt_state), None, count)[0]

    return {"forward_backward": _timed(forward_backward, params, batches),
            "optimiser": _timed(optimise, params, opt_state, grads)}


def profile_pqn(trainer, state) -> tuple[dict, int, dict]:
    """Each phase's program for one rollout, the env steps of a rollout, and the phases' batch sizes."""
    config = trainer.config
    hyper = common.hyperparams(config)
    steps, envs = config.rollout_steps, config.num_envs
    iterations = jnp.arange(steps, dtype=jnp.int32)
    after, (rollout, _) = jax.jit(lambda s: jax.lax.scan(functools.partial(pqn.collect_step, trainer, hyper), s,
                                                         iterations))(state)
    phases, _ = _env_phases(trainer, state, steps)
    phases["acting_forward"] = _acting(trainer, state.params, rollout["obs"])
    def bootstrap(params, rollout, obs):
        if "final_obs" in rollout:  # 4bb3db5: a forward of every step's final observation, rendered while collecting
            return pqn.targets(trainer, hyper, params, rollout)
        return pqn.targets(trainer, hyper, params, rollout, obs)

    phases["bootstrap"] = _timed(bootstrap, after.params, rollout, after.obs)
    g_t = jax.jit(bootstrap)(after.params, rollout, after.obs)
    columns = {"obs": rollout["obs"], "action": rollout["action"], "target": g_t}
    size, minibatch = steps * envs, steps * envs // config.num_minibatches
    count = config.num_epochs * config.num_minibatches

    def gather(key):
        orders = jax.vmap(lambda k: jax.random.permutation(k, size))(jax.random.split(key, config.num_epochs))

        def body(_, indices):
            return None, jax.tree.map(lambda x: x[indices // envs, indices % envs], columns)
        return jax.lax.scan(body, None, orders.reshape(-1, minibatch))[1]

    phases["sampling_gathering"] = _timed(gather, jax.random.key(2))
    phases.update(_gradient_phases(trainer, after.params, after.opt_state, jax.jit(gather)(jax.random.key(2)),
                                   lambda p, b: pqn.q_loss(trainer, hyper, p, b)))
    truncations = int(jnp.sum(rollout["truncated"]))
    return phases, steps * envs, {"acting_batch": envs, "minibatch": minibatch, "gradient_steps": count,
                                  "truncations_in_rollout": truncations}


def profile_dqn(trainer, state) -> tuple[dict, int, dict]:
    """Each phase's program over the env steps between learn steps (one learn burst)."""
    config = trainer.config
    hyper = common.hyperparams(config)
    steps = config.iterations_per_update
    phases, observations = _env_phases(trainer, state, steps)
    phases["acting_forward"] = _acting(trainer, state.params, observations)
    count = config.updates_per_iteration

    def sample(state, key):
        def body(key, _):
            key, key_sample = jax.random.split(key)
            env, columns = trainer.buffer.sample_indices(state.replay, key_sample)
            window = trainer.buffer.take(state.replay.items, env, columns)
            obs_tm1, steps_, next_obs = trainer.codec.decode(window, trainer.env_params)
            done = steps_["terminated"] | steps_["truncated"]
            reward, discount, last = jax.vmap(losses.n_step_target, in_axes=(0, 0, 0, None))(
                steps_["reward"], steps_["terminated"], done, hyper.gamma)
            return key, (obs_tm1, steps_["action"][:, 0], reward, discount, next_obs(last))
        return jax.lax.scan(body, key, None, count)[1]

    phases["sampling_gathering"] = _timed(sample, state, jax.random.key(3))
    loss = lambda p, b: dqn.td_loss(trainer, p, state.target_params, *b)  # noqa: E731
    phases.update(_gradient_phases(trainer, state.params, state.opt_state, jax.jit(sample)(state, jax.random.key(3)),
                                   loss))
    return phases, steps * config.num_envs, {"acting_batch": config.num_envs, "minibatch": config.batch_size,
                                             "gradient_steps": count}


FLOPS_PER_ITEM = {"acting_forward": "forward", "forward_backward": "train"}


def measure(algorithm: str, torso: str, env_name: str, config: TrainConfig, quick: bool, repeats: int) -> dict:
    trainer = make_train(config)
    chunk = config.rollout_steps * (4 if quick else 16) if algorithm == "pqn" else config.iterations_per_update * 32
    run = jax.jit(lambda s, first: trainer.run(s, first, chunk)[0])
    state = trainer.init(jax.random.key(0))
    # Warm-up past DQN's learning start, so the whole is timed where it learns (and its replay is full enough).
    warm = max(config.warmup_iterations + 1, chunk) if algorithm == "dqn" else chunk
    warm_run = jax.jit(lambda s: trainer.run(s, jnp.int32(0), -(-warm // chunk) * chunk)[0])
    state = jax.block_until_ready(warm_run(state))
    first = jnp.int32(-(-warm // chunk) * chunk)
    compiled = run.lower(state, first).compile()
    jax.block_until_ready(compiled(state, first))
    programs, env_steps, shapes = (profile_pqn if algorithm == "pqn" else profile_dqn)(trainer, state)
    seconds = _round_robin({"whole": lambda: jax.block_until_ready(compiled(state, first)), **programs}, repeats)
    whole_per_env_step = seconds.pop("whole") / (chunk * config.num_envs)
    phases = seconds
    fwd = flops.forward(config.conv_features, config.hidden)
    per_item = {"forward": fwd, "train": fwd + flops.backward(config.conv_features, config.hidden)}
    if algorithm == "dqn":
        per_item["train"] += (2 if config.double_dqn else 1) * fwd
    rows = {}
    for name, seconds in phases.items():
        row = {"seconds_per_env_step": seconds / env_steps, "share": seconds / env_steps / whole_per_env_step}
        if name in FLOPS_PER_ITEM:
            items = env_steps if name == "acting_forward" else shapes["minibatch"] * shapes["gradient_steps"]
            row["gflops_per_s"] = per_item[FLOPS_PER_ITEM[name]] * items / seconds / 1e9
        rows[name] = row
    total = sum(r["seconds_per_env_step"] for r in rows.values())
    # The work a learner must do per env step: the acting forward and its share of the training passes (and DQN's
    # bootstrap forwards), not forwards it repeats (4bb3db5's PQN valued every final observation a second time).
    needed = (fwd + config.num_epochs * per_item["train"] if algorithm == "pqn" else flops.per_env_step(config))
    return {"algorithm": algorithm, "torso": torso, "env": env_name, "num_envs": config.num_envs, **shapes,
            "env_steps_per_s": 1 / whole_per_env_step, "phases": rows, "phases_sum_over_whole": total /
            whole_per_env_step, "learner_gflops_per_s": needed / whole_per_env_step / 1e9}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="two configurations, fewer repeats (a smoke run)")
    parser.add_argument("--algorithms", default="pqn,dqn", help="comma-separated: pqn, dqn")
    parser.add_argument("--out", default="benchmarks/results/learner_profile.json")
    args = parser.parse_args()
    repeats = 2 if args.quick else REPEATS
    rows = []
    for algorithm, torso, env_name, config in configs(args.quick, tuple(args.algorithms.split(","))):
        row = measure(algorithm, torso, env_name, config, args.quick, repeats)
        rows.append(row)
        top = sorted(row["phases"].items(), key=lambda kv: -kv[1]["share"])[:3]
        print(f"{algorithm} {torso:6s} {env_name:8s}: {row['env_steps_per_s']:7.0f} env steps/s, phases sum "
              f"{row['phases_sum_over_whole']:.2f}x the whole; top: " +
              ", ".join(f"{name} {100 * r['share']:.0f}%" for name, r in top), flush=True)
    # studies.report renders the table; it needs this checkout's jaxplan (not a baseline's on PYTHONPATH).
    sys.path.append(os.path.join(os.path.dirname(os.path.abspath(__file__)), ".."))
    try:
        from studies import report
        render = report.learner_profile
    except ImportError:
        render = lambda record: "(no table: studies.report needs this checkout's jaxplan)"  # noqa: E731
    write_record(args.out, "make bench-profile", args.quick, repeats, render, rows=rows)


if __name__ == "__main__":
    main()
