"""PQN: online Q(lambda) over many parallel environments, no replay and no target network.

Gallici et al., "Simplifying Deep Temporal Difference Learning" (ICLR 2025). Each learning
phase collects `rollout_steps` epsilon-greedy steps of every env, computes Peng's Q(lambda)
targets backward over the rollout from the current network (`losses.lambda_returns`), then
takes `num_epochs` passes of `num_minibatches` gradient steps over the rollout, shuffled.
Terminations and truncations stay apart: a truncated step bootstraps from the episode's final
observation and its return does not run into the next episode.

The parameters do not change during a rollout, so the targets' bootstrap values are the Q values
the rollout already computed to act: a step that did not end an episode bootstraps from the next
step's acting forward, and only a truncated step needs a forward of its own, on its final
observation, rendered just for it (`bootstrap_values`). A terminated step bootstraps from nothing.

`make_train(config)` returns a `Trainer` with the same `init`, `run` and `train` as DQN's,
so the CLI, checkpoints, resume and evaluation are shared. `run` takes vectorised env steps
in whole rollouts.
"""

from __future__ import annotations

import dataclasses
import functools
from collections.abc import Callable
from typing import Any

import jax
import jax.numpy as jnp
import optax
from flax import struct

from jaxplan.agents import common, losses
from jaxplan.agents.config import TrainConfig
from jaxplan.agents.networks import QNetwork
from jaxplan.agents.shards import ONE_BLOCK, Shards
from jaxplan.compat.by_name import make
from jaxplan.world.environment import batched_step


@struct.dataclass
class TrainState:
    """Everything a PQN run carries between rollouts; checkpointed whole."""

    params: Any
    opt_state: Any
    env_state: Any  # batched over num_envs
    obs: jax.Array  # (num_envs, ...) current observations
    episode_return: jax.Array  # (num_envs,) float32
    episode_length: jax.Array  # (num_envs,) int32
    updates: jax.Array  # () int32, gradient steps so far
    key: jax.Array  # (2,) uint32 raw key data
    ema_params: Any = None  # the Polyak average of params (TrainConfig.params_ema), None when not kept

    @property
    def policy_params(self) -> Any:
        """The greedy policy's parameters: the average where one is kept, else the last iterate."""
        return self.params if self.ema_params is None else self.ema_params


@dataclasses.dataclass(frozen=True)
class Trainer:
    """The pieces of a PQN run, all static; its methods are pure and jittable."""

    config: TrainConfig
    env: Any
    env_params: Any
    network: QNetwork
    optimizer: optax.GradientTransformation
    # What a step keeps to bootstrap a truncation from: (info) -> the final state (the ball world) or observation,
    # and (those, env_params) -> their observations; only truncated steps' are ever rendered.
    final_of: Callable[[dict], Any]
    observe_final: Callable[[Any, Any], jax.Array]
    teacher: Callable | None = None  # a planner (key, state, params) -> action on the true state, or None
    # How the envs are split over devices (jaxplan.training.distributed); one block by default.
    shards: Shards = ONE_BLOCK

    @property
    def local_envs(self) -> int:
        return self.config.num_envs // self.shards.count

    def init(self, key: jax.Array, hyper: common.Hyperparams | None = None) -> TrainState:
        """The whole run's state, made outside any device split (jaxplan.training.distributed places it)."""
        config = self.config
        key_env, key_net, key_run = jax.random.split(key, 3)
        obs, env_state = jax.vmap(self.env.reset, in_axes=(0, None))(jax.random.split(key_env, config.num_envs),
                                                                      common.env_params(self, hyper))
        params = self.network.init(key_net, obs[:1])
        return TrainState(params=params, opt_state=self.optimizer.init(params), env_state=env_state, obs=obs,
                          episode_return=jnp.zeros(config.num_envs, jnp.float32),
                          episode_length=jnp.zeros(config.num_envs, jnp.int32),
                          updates=jnp.zeros((), jnp.int32), key=jax.random.key_data(key_run),
                          ema_params=params if config.params_ema > 0 else None)

    def run(self, state: TrainState, first_iteration: jax.Array, num_iterations: int,
            hyper: common.Hyperparams | None = None) -> tuple[TrainState, dict]:
        """`num_iterations` vectorised env steps (static, whole rollouts) from `first_iteration`,
        with the numeric knobs `hyper` (traced; the config's when None).

        Metrics come per vectorised step, as DQN's do: a rollout's loss and Q sit on its last
        step, the one flagged `updated`.
        """
        steps = self.config.rollout_steps
        if num_iterations % steps:
            raise ValueError(f"PQN runs whole rollouts: num_iterations must be a multiple of rollout_steps "
                             f"({steps}), got {num_iterations}")
        hyper = common.hyperparams(self.config) if hyper is None else hyper
        iterations = first_iteration + jnp.arange(num_iterations, dtype=jnp.int32)
        state, metrics = jax.lax.scan(functools.partial(rollout_and_learn, self, hyper), state,
                                      iterations.reshape(-1, steps))
        return state, jax.tree.map(lambda x: x.reshape(num_iterations, *x.shape[2:]), metrics)

    def train(self, key: jax.Array, hyper: common.Hyperparams | None = None) -> tuple[TrainState, dict]:
        """The whole run in one program: `jax.jit(jax.vmap(trainer.train))(keys)` trains many seeds,
        and vmapping over `hyper` too trains many settings."""
        return self.run(self.init(key, hyper), jnp.int32(0), self.config.iterations, hyper)


def make_train(config: TrainConfig, env: Any = None, env_params: Any = None, shards: Shards = ONE_BLOCK) -> Trainer:
    """A PQN Trainer for `config`; `env` (with `env_params`) overrides `config.env`; `shards` splits
    the envs, the rollout and each minibatch into equal blocks over a mesh axis (`jaxplan.training.distributed`).

    The ball world's final observations are rendered from `info["final_state"]`, for truncated steps
    only; any other gymnax-style env must give `info["final_observation"]`.
    """
    common.check_names(config, env_given=env is not None)
    if env is None:
        env, env_params = make(config.env, **dict(config.env_overrides))
    elif env_params is None:
        env_params = env.default_params
    if hasattr(env, "observe"):  # the ball world: keep the final state, render it only where a step truncated
        def final_of(info):
            return info["final_state"] if "final_state" in info else info["final_observation"]

        def observe_final(final, params):
            if isinstance(final, jax.Array):
                return final
            return jax.vmap(env.observe, in_axes=(0, None))(final, params)
    else:
        def final_of(info):
            if "final_observation" not in info:
                raise ValueError("PQN needs info['final_observation'] (or info['final_state'] and env.observe) "
                                 "from env.step, to bootstrap at truncations")
            return info["final_observation"]

        def observe_final(final, params):
            del params
            return final

    network = common.make_network(config, env.action_space(env_params).n)
    common.check_shards(config, shards)
    teacher = None
    if config.teacher:
        from jaxplan.evaluation.planners import (
            PLANNERS,  # late: the planners import the evaluation, which imports the world
        )

        teacher = PLANNERS[config.teacher]
    return Trainer(config, env, env_params, network, common.make_optimizer(config), final_of, observe_final,
                   teacher, shards)


def collect_step(trainer: Trainer, hyper: common.Hyperparams, state: TrainState,
                 iteration: jax.Array) -> tuple[TrainState, tuple[dict, dict]]:
    """Act epsilon-greedily in every env and step it; the transition and the step's tallies."""
    key, key_act, key_step = jax.random.split(jax.random.wrap_key_data(state.key), 3)
    epsilon = common.epsilon(hyper, iteration * trainer.config.num_envs, trainer.config.total_env_steps)
    q = trainer.network.apply(state.params, state.obs)
    actions = common.epsilon_greedy(key_act, q, epsilon, trainer.shards)
    env_params = common.env_params(trainer, hyper)
    step = batched_step(trainer.env)
    obs, env_state, reward, terminated, truncated, info = step(
        trainer.shards.block(jax.random.split(key_step, trainer.config.num_envs)), state.env_state, actions, env_params)
    # The value of the observation acted on (the previous step's bootstrap value) and what a truncation needs.
    transition = {"obs": state.obs, "action": actions, "reward": reward, "terminated": terminated,
                  "truncated": truncated, "value": jnp.max(q, -1), "final": trainer.final_of(info)}
    if trainer.teacher is not None:  # labelled from the state the observation was drawn from: DAgger's states
        teacher_keys = trainer.shards.block(jax.random.split(jax.random.fold_in(key_act, 1), trainer.config.num_envs))
        transition["teacher_action"] = jax.vmap(trainer.teacher, in_axes=(0, 0, None))(
            teacher_keys, state.env_state, env_params)
    metrics, episode_return, episode_length = common.episode_tallies(
        state.episode_return, state.episode_length, reward, terminated, truncated, info, trainer.shards,
        len(common.components_of(trainer.env)))
    metrics["epsilon"] = epsilon
    state = state.replace(env_state=env_state, obs=obs, episode_return=episode_return,
                          episode_length=episode_length, key=jax.random.key_data(key))
    return state, (transition, metrics)


def bootstrap_values(trainer: Trainer, params: Any, rollout: dict, next_obs: jax.Array, env_params: Any) -> jax.Array:
    """(rollout_steps, num_envs) max_a Q of the state each step led to, from the rollout's own params.

    A step that did not end its episode led to the next step's observation, whose value the next
    step's acting forward computed (`rollout["value"]`); the last step's is one forward of `next_obs`,
    the observations after the rollout. A truncated step led to its final state: those are gathered,
    rendered and valued in blocks of `local_envs`, as many blocks as there are truncations (none in
    most rollouts). A terminated step's value is never used (its discount is 0) and is left as found.
    """
    value_of = lambda obs: jnp.max(trainer.network.apply(params, obs), -1)  # noqa: E731
    v_t = jnp.concatenate([rollout["value"][1:], value_of(next_obs)[None]])
    truncated = rollout["truncated"].reshape(-1)
    size, block = truncated.shape[0], trainer.local_envs
    count = jnp.sum(truncated.astype(jnp.int32))
    # The truncated steps' flat indices first, then `size` (a slot past the end that absorbs the padding).
    where = jnp.nonzero(truncated, size=size + block, fill_value=size)[0]
    finals = jax.tree.map(lambda x: x.reshape(size, *x.shape[2:]), rollout["final"])

    def value_block(i, values):
        index = jax.lax.dynamic_slice_in_dim(where, i * block, block)
        final = jax.tree.map(lambda x: x[jnp.minimum(index, size - 1)], finals)
        return values.at[index].set(value_of(trainer.observe_final(final, env_params)))

    values = jnp.concatenate([v_t.reshape(-1), jnp.zeros(1, v_t.dtype)])
    values = jax.lax.fori_loop(0, (count + block - 1) // block, value_block, values)
    return values[:size].reshape(v_t.shape)


def targets(trainer: Trainer, hyper: common.Hyperparams, params: Any, rollout: dict, next_obs: jax.Array,
            env_params: Any = None) -> jax.Array:
    """(rollout_steps, num_envs) Q(lambda) targets of a rollout collected with `params`, whose envs
    are at `next_obs` after it (`bootstrap_values`)."""
    env_params = common.env_params(trainer, hyper) if env_params is None else env_params
    v_t = bootstrap_values(trainer, params, rollout, next_obs, env_params)
    discount_t = hyper.gamma * (1.0 - rollout["terminated"].astype(jnp.float32))
    lambda_t = hyper.q_lambda * (1.0 - rollout["truncated"].astype(jnp.float32))
    returns = jax.vmap(losses.lambda_returns, in_axes=1, out_axes=1)
    return returns(rollout["reward"], discount_t, v_t, lambda_t)


def q_loss(trainer: Trainer, hyper: common.Hyperparams, params: Any, batch: dict):
    """Mean loss of Q(obs, action) against the fixed targets, plus the teacher's large-margin loss
    where there is a teacher; the batch's mean max-Q and the share of greedy actions that are the
    teacher's (0 without one)."""
    q_tm1 = trainer.network.apply(params, batch["obs"])
    td = batch["target"] - jnp.take_along_axis(q_tm1, batch["action"][:, None], -1)[:, 0]
    loss = jnp.mean(losses.huber_loss(td) if trainer.config.loss == "huber" else losses.squared_loss(td))
    agreement = jnp.zeros(())
    if "teacher_action" in batch:
        margin = jax.vmap(losses.large_margin_loss, in_axes=(0, 0, None))(q_tm1, batch["teacher_action"],
                                                                         hyper.teacher_margin)
        loss = loss + hyper.teacher_weight * jnp.mean(margin)
        agreement = jnp.mean((jnp.argmax(q_tm1, -1) == batch["teacher_action"]).astype(jnp.float32))
    # Over every device's block of the minibatch: the gradient is then the whole minibatch's (as in DQN's td_loss).
    return trainer.shards.mean((loss, (jnp.mean(jnp.max(q_tm1, -1)), agreement)))


def learn(trainer: Trainer, hyper: common.Hyperparams, state: TrainState, rollout: dict) -> tuple[TrainState, dict]:
    """num_epochs shuffled passes of num_minibatches gradient steps over the rollout. Split over
    devices, each minibatch is the whole run's (gathered from every block of envs), each device
    differentiates its block of it, and the gradients are averaged."""
    config, shards = trainer.config, trainer.shards
    g_t = targets(trainer, hyper, state.params, rollout, state.obs)
    columns = {"obs": rollout["obs"], "action": rollout["action"], "target": g_t}  # (rollout_steps, envs, ...)
    if "teacher_action" in rollout:
        columns["teacher_action"] = rollout["teacher_action"]
    size = config.rollout_steps * config.num_envs
    key, key_shuffle = jax.random.split(jax.random.wrap_key_data(state.key))
    steps_per_phase = config.num_epochs * config.num_minibatches
    total_updates = config.iterations // config.rollout_steps * steps_per_phase
    rate = common.learning_rate(hyper, state.updates.astype(jnp.float32) / total_updates)

    def gradient_step(carry, indices):
        params, opt_state, ema_params = carry
        step, env = indices // config.num_envs, indices % config.num_envs  # flat index = step * num_envs + env
        batch = shards.gather(lambda local: jax.tree.map(lambda x: x[step, local], columns), env, trainer.local_envs)
        batch = jax.tree.map(shards.block, batch)
        (loss, (mean_q, agreement)), grads = jax.value_and_grad(functools.partial(q_loss, trainer, hyper),
                                                                has_aux=True)(params, batch)
        params, opt_state = common.apply_gradients(trainer.optimizer, grads, opt_state, params, rate)
        if ema_params is not None:  # the acting policy's average; learning itself never reads it
            ema_params = optax.incremental_update(params, ema_params, 1.0 - hyper.params_ema)
        return (params, opt_state, ema_params), {"loss": loss, "mean_q": mean_q, "teacher_agreement": agreement}

    orders = jax.vmap(lambda k: jax.random.permutation(k, size))(jax.random.split(key_shuffle, config.num_epochs))
    (params, opt_state, ema_params), metrics = jax.lax.scan(
        gradient_step, (state.params, state.opt_state, state.ema_params),
        orders.reshape(-1, size // config.num_minibatches))
    state = state.replace(params=params, opt_state=opt_state, ema_params=ema_params,
                          updates=state.updates + steps_per_phase,
                          key=jax.random.key_data(key))
    return state, jax.tree.map(jnp.mean, metrics)


def rollout_and_learn(trainer: Trainer, hyper: common.Hyperparams, state: TrainState,
                      iterations: jax.Array) -> tuple[TrainState, dict]:
    """The scanned body: one rollout of every env, then its learning phase; per-step metrics."""
    state, (rollout, metrics) = jax.lax.scan(functools.partial(collect_step, trainer, hyper), state, iterations)
    state, learned = learn(trainer, hyper, state, rollout)
    last = jnp.arange(iterations.shape[0]) == iterations.shape[0] - 1
    logged = ("loss", "mean_q", "teacher_agreement") if trainer.teacher is not None else ("loss", "mean_q")
    metrics.update({name: jnp.where(last, learned[name], 0.0) for name in logged}, updated=last)
    return state, metrics
