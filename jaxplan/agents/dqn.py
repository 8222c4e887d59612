"""The fused DQN trainer: collect, add and learn inside one `jax.lax.scan`.

`make_train(config)` returns a `Trainer` whose `train(key)` is jittable and vmappable
over keys (PureJaxRL's shape); `run(state, first_iteration, n)` is the same scan cut
into chunks, so the host can log and checkpoint between them. The scanned body calls
named steps (`collect_step`, `learn_step`) that take and return explicit state.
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
from jaxplan.agents.replay import ReplayBuffer, ReplayState, make_replay_buffer
from jaxplan.agents.shards import ONE_BLOCK, Shards
from jaxplan.compat.by_name import make
from jaxplan.pytree import select
from jaxplan.world.environment import Environment, batched_step


@struct.dataclass
class TrainState:
    """Everything a run carries from one step to the next; checkpointed whole."""

    params: Any
    target_params: Any
    opt_state: Any
    replay: ReplayState
    env_state: Any  # batched over num_envs
    obs: jax.Array  # (num_envs, ...) current observations
    episode_return: jax.Array  # (num_envs,) float32, return so far of the running episodes
    episode_length: jax.Array  # (num_envs,) int32
    updates: jax.Array  # () int32, gradient updates so far
    key: jax.Array  # (2,) uint32 raw key data: plain arrays checkpoint anywhere

    @property
    def policy_params(self) -> Any:
        """The greedy policy's parameters (PQN's state may hold an average instead)."""
        return self.params


@dataclasses.dataclass(frozen=True)
class Codec:
    """How one env step becomes a replay item, and a sampled window a batch of transitions.

    State replay (the ball world): each item keeps the world state after the step and the
    step's key; the state before step t is the state after t - 1, or the reset that key
    produced. Frames are rendered at sample time, so none is stored. Frame replay (any
    env with the gymnax-style step): each item keeps the observation and the final
    observation of the step.
    """

    encode: Callable[..., dict]
    decode: Callable[[dict, Any], tuple]  # (window, env_params) -> (obs_tm1, steps, next_obs)
    sequence_length: int


def state_codec(env: Environment, n_step: int) -> Codec:
    def encode(obs, step_keys, action, reward, terminated, truncated, info):
        del obs
        return {"final_state": info["final_state"], "step_key": jax.random.key_data(step_keys), "action": action,
                "reward": reward, "terminated": terminated, "truncated": truncated}

    def decode(window, env_params):
        observe = jax.vmap(env.observe, in_axes=(0, None))
        previous = jax.tree.map(lambda x: x[:, 0], window)
        reset = jax.vmap(env.reset_for_step, in_axes=(0, None))(jax.random.wrap_key_data(previous["step_key"]),
                                                                  env_params)
        ended = previous["terminated"] | previous["truncated"]
        state_tm1 = select(ended, reset, previous["final_state"])
        steps = jax.tree.map(lambda x: x[:, 1:], window)

        def next_obs(last):
            pick = jax.tree.map(lambda x: x[jnp.arange(x.shape[0]), last], steps["final_state"])
            return observe(pick, env_params)

        return observe(state_tm1, env_params), steps, next_obs

    return Codec(encode, decode, n_step + 1)


def frame_codec(n_step: int) -> Codec:
    def encode(obs, step_keys, action, reward, terminated, truncated, info):
        if "final_observation" not in info:
            raise ValueError("frame replay needs info['final_observation'] from env.step, to bootstrap correctly "
                             "at truncations")
        return {"obs": obs, "next_obs": info["final_observation"], "action": action, "reward": reward,
                "terminated": terminated, "truncated": truncated}

    def decode(window, env_params):
        del env_params

        def next_obs(last):
            return window["next_obs"][jnp.arange(last.shape[0]), last]

        return window["obs"][:, 0], window, next_obs

    return Codec(encode, decode, n_step)


@dataclasses.dataclass(frozen=True)
class Trainer:
    """The pieces of a DQN run, all static; its methods are pure and jittable."""

    config: TrainConfig
    env: Any
    env_params: Any
    network: QNetwork
    optimizer: optax.GradientTransformation
    buffer: ReplayBuffer
    codec: Codec
    # How the envs are split over devices (jaxplan.training.distributed); one block by default.
    shards: Shards = ONE_BLOCK

    @property
    def local_envs(self) -> int:
        return self.config.num_envs // self.shards.count

    def init(self, key: jax.Array, hyper: common.Hyperparams | None = None) -> TrainState:
        # The whole run's state, made outside any device split (jaxplan.training.distributed places it).
        return init_state(dataclasses.replace(self, shards=Shards()), key, common.env_params(self, hyper))

    def run(self, state: TrainState, first_iteration: jax.Array, num_iterations: int,
            hyper: common.Hyperparams | None = None) -> tuple[TrainState, dict]:
        """`num_iterations` vectorised env steps (static) from `first_iteration` (traced, unbatched),
        with the numeric knobs `hyper` (traced; the config's when None)."""
        hyper = common.hyperparams(self.config) if hyper is None else hyper
        iterations = first_iteration + jnp.arange(num_iterations, dtype=jnp.int32)
        return jax.lax.scan(lambda s, i: iteration_step(self, hyper, s, i), state, iterations)

    def train(self, key: jax.Array, hyper: common.Hyperparams | None = None) -> tuple[TrainState, dict]:
        """The whole run in one program: `jax.jit(jax.vmap(trainer.train))(keys)` trains many seeds,
        and vmapping over `hyper` too trains many settings."""
        return self.run(self.init(key, hyper), jnp.int32(0), self.config.iterations, hyper)


def make_train(config: TrainConfig, env: Any = None, env_params: Any = None, shards: Shards = ONE_BLOCK) -> Trainer:
    """A Trainer for `config`; `env` (with `env_params`) overrides `config.env`.

    Environments with `observe` and `reset_for_step` (the ball world) get state replay;
    any other gymnax-style environment gets frame replay. `shards` splits the envs, the replay
    and each batch into equal blocks over a mesh axis (`jaxplan.training.distributed`).
    """
    common.check_names(config, env_given=env is not None)
    if env is None:
        env, env_params = make(config.env, **dict(config.env_overrides))
    elif env_params is None:
        env_params = env.default_params
    num_actions = env.action_space(env_params).n
    network = common.make_network(config, num_actions)
    optimizer = common.make_optimizer(config)
    stateful = hasattr(env, "observe") and hasattr(env, "reset_for_step")
    codec = state_codec(env, config.n_step) if stateful else frame_codec(config.n_step)
    buffer = make_replay_buffer(config.buffer_size, config.num_envs, config.batch_size, codec.sequence_length)
    common.check_shards(config, shards)
    return Trainer(config, env, env_params, network, optimizer, buffer, codec, shards)


def init_state(trainer: Trainer, key: jax.Array, env_params: Any) -> TrainState:
    """Fresh parameters, environments and an empty buffer; every key named by its use."""
    config = trainer.config
    key_env, key_net, key_run = jax.random.split(key, 3)
    reset = jax.vmap(trainer.env.reset, in_axes=(0, None))
    obs, env_state = reset(jax.random.split(key_env, config.num_envs), env_params)
    params = trainer.network.init(key_net, obs[:1])
    example = jax.eval_shape(lambda: _env_step(trainer, env_params, env_state, obs,
                                               jnp.zeros(config.num_envs, jnp.int32), jax.random.key(0))[0])
    return TrainState(
        params=params, target_params=params, opt_state=trainer.optimizer.init(params),
        replay=trainer.buffer.init(example), env_state=env_state, obs=obs,
        episode_return=jnp.zeros(config.num_envs, jnp.float32),
        episode_length=jnp.zeros(config.num_envs, jnp.int32),
        updates=jnp.zeros((), jnp.int32), key=jax.random.key_data(key_run))


def _env_step(trainer: Trainer, env_params, env_state, obs, actions, key):
    """One vectorised step and the replay item it makes."""
    step_keys = trainer.shards.block(jax.random.split(key, trainer.config.num_envs))
    step = batched_step(trainer.env)
    next_obs, env_state, reward, terminated, truncated, info = step(step_keys, env_state, actions, env_params)
    item = trainer.codec.encode(obs, step_keys, actions, reward, terminated, truncated, info)
    return item, (next_obs, env_state, reward, terminated, truncated, info)


def collect_step(trainer: Trainer, hyper: common.Hyperparams, state: TrainState,
                 iteration: jax.Array) -> tuple[TrainState, dict]:
    """Act epsilon-greedily in every env, step (auto-reset), add to replay; episode tallies."""
    key, key_act, key_step = jax.random.split(jax.random.wrap_key_data(state.key), 3)
    epsilon = common.epsilon(hyper, iteration * trainer.config.num_envs, trainer.config.total_env_steps)
    actions = common.epsilon_greedy(key_act, trainer.network.apply(state.params, state.obs), epsilon, trainer.shards)
    item, (obs, env_state, reward, terminated, truncated, info) = _env_step(
        trainer, common.env_params(trainer, hyper), state.env_state, state.obs, actions, key_step)
    metrics, episode_return, episode_length = common.episode_tallies(
        state.episode_return, state.episode_length, reward, terminated, truncated, info, trainer.shards,
        len(common.components_of(trainer.env)))
    metrics["epsilon"] = epsilon
    state = state.replace(
        replay=trainer.buffer.add(state.replay, item), env_state=env_state, obs=obs,
        episode_return=episode_return, episode_length=episode_length,
        key=jax.random.key_data(key))
    return state, metrics


def td_loss(trainer: Trainer, params, target_params, obs_tm1, a_tm1, r_t, discount_t, obs_t):
    """Mean TD loss over the batch, and the batch's mean max-Q (the paper's figure 3)."""
    q_tm1 = trainer.network.apply(params, obs_tm1)
    q_t_value = trainer.network.apply(target_params, obs_t)
    if trainer.config.double_dqn:
        q_t_selector = trainer.network.apply(params, obs_t)
        td = jax.vmap(losses.double_q_learning_td)(q_tm1, a_tm1, r_t, discount_t, q_t_value, q_t_selector)
    else:
        td = jax.vmap(losses.q_learning_td)(q_tm1, a_tm1, r_t, discount_t, q_t_value)
    loss = losses.huber_loss(td) if trainer.config.loss == "huber" else losses.squared_loss(td)
    # Means over the whole batch, every device's block of it: differentiating this mean gives the
    # whole batch's gradient on every device (shard_map sums a replicated input's gradient over blocks).
    return trainer.shards.mean((jnp.mean(loss), jnp.mean(jnp.max(q_tm1, -1))))


def learn_step(trainer: Trainer, hyper: common.Hyperparams, state: TrainState) -> tuple[TrainState, dict]:
    """Sample a batch, take one gradient step, update the target network. Split over devices, the
    batch is the whole run's (gathered from every replay block), each device renders and
    differentiates its block of it, and the gradients are averaged."""
    config, shards = trainer.config, trainer.shards
    key, key_sample = jax.random.split(jax.random.wrap_key_data(state.key))
    env, columns = trainer.buffer.sample_indices(state.replay, key_sample)
    window = shards.gather(lambda local: trainer.buffer.take(state.replay.items, local, columns), env,
                           trainer.local_envs)
    window = jax.tree.map(shards.block, window)
    obs_tm1, steps, next_obs = trainer.codec.decode(window, common.env_params(trainer, hyper))
    done = steps["terminated"] | steps["truncated"]
    reward, discount, last = jax.vmap(losses.n_step_target, in_axes=(0, 0, 0, None))(
        steps["reward"], steps["terminated"], done, hyper.gamma)
    (loss, mean_q), grads = jax.value_and_grad(functools.partial(td_loss, trainer), has_aux=True)(
        state.params, state.target_params, obs_tm1, steps["action"][:, 0], reward, discount, next_obs(last))
    count = state.updates + 1
    params, opt_state = common.apply_gradients(trainer.optimizer, grads, state.opt_state, state.params,
                                               hyper.learning_rate)
    with common.optax_promotion():
        if config.target_tau < 1.0:  # Polyak averaging at the traced rate; the choice itself is static
            target = optax.incremental_update(params, state.target_params, hyper.target_tau)
        else:
            target = optax.periodic_update(params, state.target_params, count, config.target_update_period)
    state = state.replace(params=params, target_params=target, opt_state=opt_state, updates=count,
                          key=jax.random.key_data(key))
    return state, {"loss": loss, "mean_q": mean_q}


def learn_burst(trainer: Trainer, hyper: common.Hyperparams, state: TrainState) -> tuple[TrainState, dict]:
    """updates_per_iteration learn steps; their mean loss and Q."""
    state, metrics = jax.lax.scan(lambda s, _: learn_step(trainer, hyper, s), state, None,
                                  trainer.config.updates_per_iteration)
    metrics = jax.tree.map(jnp.mean, metrics)
    return state, {**metrics, "updated": jnp.ones((), bool)}


def _no_learning(trainer: Trainer, state: TrainState) -> tuple[TrainState, dict]:
    return state, {"loss": jnp.zeros(()), "mean_q": jnp.zeros(()), "updated": jnp.zeros((), bool)}


def iteration_step(trainer: Trainer, hyper: common.Hyperparams, state: TrainState,
                   iteration: jax.Array) -> tuple[TrainState, dict]:
    """The scanned body: collect, then learn on schedule once warm.

    `iteration` comes from the scan's inputs, never from the (possibly seed-batched)
    carry, so the cond below stays a real branch under vmap instead of a select.
    """
    config = trainer.config
    state, metrics = collect_step(trainer, hyper, state, iteration)
    warm = iteration >= max(config.warmup_iterations, trainer.codec.sequence_length)
    due = (iteration % config.iterations_per_update) == 0
    state, learned = jax.lax.cond(warm & due, functools.partial(learn_burst, trainer, hyper),
                                  functools.partial(_no_learning, trainer), state)
    return state, {**metrics, **learned}
