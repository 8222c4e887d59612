"""What every agent shares: the Q-network and optimiser a config asks for, exploration, episode tallies."""

from __future__ import annotations

import dataclasses
from typing import Any

import jax
import jax.numpy as jnp
import optax
from flax import struct

from jaxplan.agents.config import TrainConfig, require
from jaxplan.agents.networks import QNetwork
from jaxplan.agents.shards import ONE_BLOCK, Shards
from jaxplan.evaluation import splits
from jaxplan.world.registry import registered


@struct.dataclass
class Hyperparams:
    """The numeric knobs a learner reads as traced inputs, not constants baked into its program:
    `jax.vmap` over a batch of them trains that many settings in one program (`jaxplan.sweep`).
    Each is the `TrainConfig` field of the same name; a learner ignores those it has no use for.
    `env_params`, when given, replaces the trainer's env params (their traced fields, such as the
    reward weights, may then differ across the batch; static ones must match the trainer's)."""

    learning_rate: jax.Array
    gamma: jax.Array
    q_lambda: jax.Array
    epsilon_start: jax.Array
    epsilon_end: jax.Array
    epsilon_fraction: jax.Array
    target_tau: jax.Array
    teacher_weight: jax.Array
    teacher_margin: jax.Array
    lr_decay: jax.Array
    params_ema: jax.Array
    env_params: Any = None


TRACED_FIELDS = tuple(field.name for field in dataclasses.fields(Hyperparams) if field.name != "env_params")


def hyperparams(config: TrainConfig, env_params: Any = None) -> Hyperparams:
    """The config's values of the traced knobs, as float32 scalars, and `env_params` (None: the trainer's)."""
    return Hyperparams(**{name: jnp.float32(getattr(config, name)) for name in TRACED_FIELDS}, env_params=env_params)


def env_params(trainer: Any, hyper: Hyperparams | None) -> Any:
    """The env params a learner steps with: those in `hyper` when given, else the trainer's."""
    return trainer.env_params if hyper is None or hyper.env_params is None else hyper.env_params


def optax_promotion():
    """optax mixes int counts with float constants, which strict dtype promotion (our tests'
    setting) rejects; its calls run under standard promotion."""
    return jax.numpy_dtype_promotion("standard")


def make_network(config: TrainConfig, num_actions: int) -> QNetwork:
    """The config's Q-network, with `auto` implementation and dtype resolved for this backend."""
    on_cpu = jax.default_backend() == "cpu"
    conv_impl = ("patches" if on_cpu else "xla") if config.conv_impl == "auto" else config.conv_impl
    # float32 on CPU by measurement (benchmarks/update_throughput.py); bfloat16 where matrix units take it.
    dtype = ("float32" if on_cpu else "bfloat16") if config.compute_dtype == "auto" else config.compute_dtype
    return QNetwork(num_actions, conv_features=config.conv_features, hidden=config.hidden,
                    mlp_features=config.mlp_features,
                    dueling=config.dueling, layer_norm=config.layer_norm,
                    conv_impl=conv_impl, dtype=jnp.dtype(dtype))


def check_names(config: TrainConfig, env_given: bool = False) -> None:
    """ValueError naming the field unless the config's names refer to what the project has: a registered env
    (or a gymnax id; not checked when the caller gives the env), a planner as teacher, and a seed that is no
    evaluation split's root (training on a split's episodes would leak them). Every trainer factory calls it."""
    if not env_given:
        require(config, config.env in registered() or config.env.startswith("gymnax:"), "env",
                f"one of {', '.join(registered())}, or gymnax:<id> for a gymnax env")
    if config.teacher:
        from jaxplan.evaluation.planners import PLANNERS  # late: the planners import the evaluation's rollouts

        require(config, config.teacher in PLANNERS, "teacher", f"empty or one of {', '.join(PLANNERS)}")
    held_out = sorted({*splits.SPLITS.values(), *splits.RETIRED_TEST_SEEDS})
    require(config, config.seed not in held_out, "seed", f"none of the held-out split roots {held_out}")


def check_shards(config: TrainConfig, shards: Shards) -> None:
    """ValueError unless the envs and every batch split evenly over the devices: sizes are global."""
    if config.num_envs % shards.count:
        raise ValueError(f"TrainConfig.num_envs must be a multiple of the device count ({shards.count}), "
                         f"got {config.num_envs}")
    field, batch = (("batch_size", config.batch_size) if config.algorithm == "dqn" else
                    ("num_minibatches", config.num_envs * config.rollout_steps // config.num_minibatches))
    if batch % shards.count:
        raise ValueError(f"TrainConfig.{field} must give batches of a multiple of the device count "
                         f"({shards.count}) transitions, got batches of {batch}")


def seed_keys(config: TrainConfig) -> jax.Array:
    """The root key of each of the run's `num_seeds` seeds: the only randomness training draws from."""
    return jax.random.split(jax.random.key(config.seed), config.num_seeds)


def make_optimizer(config: TrainConfig) -> optax.GradientTransformation:
    """The config's optimiser at learning rate 1: `apply_gradients` scales its step by the traced
    rate. The state's tree is that of the optimiser at any rate, so checkpoints do not change."""
    base = {"adam": optax.adam, "radam": optax.radam, "sgd": optax.sgd}[config.optimizer](1.0)
    return optax.chain(optax.clip_by_global_norm(config.max_grad_norm), base) if config.max_grad_norm else base


def apply_gradients(optimizer: optax.GradientTransformation, grads, opt_state, params, learning_rate: jax.Array):
    """One optimiser step of size `learning_rate` (traced); the new params and optimiser state."""
    with optax_promotion():
        updates, opt_state = optimizer.update(grads, opt_state, params)
        updates = jax.tree.map(lambda u: (learning_rate * u).astype(u.dtype), updates)
        return optax.apply_updates(params, updates), opt_state


def learning_rate(hyper: Hyperparams, done_fraction: jax.Array) -> jax.Array:
    """The step size once `done_fraction` of the run's updates are made: linear from learning_rate down
    by the share lr_decay (1: to zero at the end, as PQN's LR_LINEAR_DECAY; 0: constant)."""
    return hyper.learning_rate * (1.0 - hyper.lr_decay * jnp.clip(done_fraction, 0.0, 1.0))


def epsilon(hyper: Hyperparams, env_steps: jax.Array, total_env_steps: int) -> jax.Array:
    """Exploration rate after `env_steps` (all envs together): linear from epsilon_start to
    epsilon_end over the first epsilon_fraction of the run, then constant."""
    decay_steps = jnp.maximum(1.0, jnp.floor(hyper.epsilon_fraction * total_env_steps))
    done = jnp.clip(env_steps.astype(jnp.float32) / decay_steps, 0.0, 1.0)
    return hyper.epsilon_start + (hyper.epsilon_end - hyper.epsilon_start) * done


def epsilon_greedy(key: jax.Array, q: jax.Array, epsilon: jax.Array, shards: Shards = ONE_BLOCK) -> jax.Array:
    """argmax q per row, or a uniform action with probability epsilon. The draws are made for the
    rows of every block and cut to this one, so they do not depend on how the envs are split."""
    key_explore, key_action = jax.random.split(key)
    rows = (shards.count * q.shape[0],)
    random_action = shards.block(jax.random.randint(key_action, rows, 0, q.shape[-1]))
    explore = shards.block(jax.random.uniform(key_explore, rows)) < epsilon
    return jnp.where(explore, random_action, jnp.argmax(q, -1)).astype(jnp.int32)


def components_of(env: Any) -> tuple[str, ...]:
    """A mixture's component names (`Environment.components`); () for any other env, gymnax's included."""
    return getattr(env, "components", ())


def episode_tallies(episode_return: jax.Array, episode_length: jax.Array, reward: jax.Array,
                    terminated: jax.Array, truncated: jax.Array, info: dict,
                    shards: Shards = ONE_BLOCK, components: int = 0) -> tuple[dict, jax.Array, jax.Array]:
    """One vectorised step's sums over the episodes it ended in every block (the metrics every
    agent logs), and the running return and length after it (reset where an episode ended).

    With `components` (a mixture's count, `Environment.components`) the episodes, successes and
    returns are also summed per component, by info["component"], as (components,) arrays."""
    done = terminated | truncated
    episode_return = episode_return + reward
    episode_length = episode_length + 1
    flag = lambda name: jnp.sum(done & info.get(name, jnp.zeros_like(done)))  # noqa: E731
    metrics = {
        "episodes": jnp.sum(done), "return_sum": jnp.sum(jnp.where(done, episode_return, 0.0)),
        "length_sum": jnp.sum(jnp.where(done, episode_length, 0)), "successes": flag("success"),
        "collisions": flag("collision"), "timeouts": jnp.sum(truncated),
    }
    if components:
        ended = done[:, None] & (info["component"][:, None] == jnp.arange(components))  # (envs, components)
        metrics["component_episodes"] = jnp.sum(ended, 0)
        metrics["component_successes"] = jnp.sum(ended & info["success"][:, None], 0)
        metrics["component_return_sum"] = jnp.sum(jnp.where(ended, episode_return[:, None], 0.0), 0)
    return shards.sum(metrics), jnp.where(done, 0.0, episode_return), jnp.where(done, 0, episode_length)
