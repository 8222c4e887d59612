"""PQN on probe environments with known Q, its targets against a hand loop, and its config checks."""

import dataclasses
import functools

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from probes import Probe, ProbeParams

from jaxplan.agents import common, losses, make_train, pqn
from jaxplan.agents.config import TrainConfig

# Uniform behaviour (epsilon 1) and actions that do not matter: Peng's Q(lambda) targets are then
# unbiased for Q*, whatever lambda, so the probes' known values are the bar.
PROBE_CONFIG = TrainConfig(algorithm="pqn", num_envs=8, rollout_steps=8, num_epochs=4, num_minibatches=8,
                           total_env_steps=4_096, log_every=4_096, checkpoint_every=4_096, learning_rate=3e-3,
                           epsilon_end=1.0, gamma=0.5, q_lambda=0.65, loss="squared", layer_norm=True,
                           mlp_features=(32, 32), eval_episodes=0)


def _train_probe(kind, **overrides):
    trainer = make_train(dataclasses.replace(PROBE_CONFIG, **overrides), env=Probe(kind, num_actions=2))
    state, _ = jax.jit(trainer.train)(jax.random.key(0))
    return trainer, state


@pytest.mark.parametrize("kind, observations, expected", [
    ("observed", [[-1.0], [1.0]], [-1.0, 1.0]),
    ("two_step", [[0.0], [1.0]], [0.5, 1.0]),  # gamma 0.5: the reward one step later is worth half
    ("time_limit", [[0.0]], [2.0]),  # truncation bootstraps: 1 + 0.5 + 0.25 + ... = 2, not 1.75
])
def test_probe_q_values(kind, observations, expected):
    trainer, state = _train_probe(kind)
    q = np.asarray(trainer.network.apply(state.params, jnp.array(observations, jnp.float32)))
    np.testing.assert_allclose(q, np.repeat(np.array(expected)[:, None], 2, axis=1), atol=0.08)
    assert int(state.updates) == 4_096 // 64 * 4 * 8  # rollouts x epochs x minibatches


def _consistent_rollout(trainer, params, steps, envs, seed):
    """A rollout of one-number observations as a real one is: each step's observation is the last step's
    final observation unless that step ended, and "value" is max Q of the observation acted on."""
    rng = np.random.default_rng(seed)
    terminated = rng.random((steps, envs)) < 0.2
    truncated = (rng.random((steps, envs)) < 0.2) & ~terminated
    final = rng.normal(size=(steps, envs, 1)).astype(np.float32)
    obs = np.empty_like(final)
    obs[0] = rng.normal(size=(envs, 1))
    for t in range(1, steps):
        fresh = rng.normal(size=(envs, 1)).astype(np.float32)
        obs[t] = np.where((terminated[t - 1] | truncated[t - 1])[:, None], fresh, final[t - 1])
    done_last = (terminated[-1] | truncated[-1])[:, None]
    next_obs = np.where(done_last, rng.normal(size=(envs, 1)).astype(np.float32), final[-1])
    value = jnp.max(trainer.network.apply(params, jnp.asarray(obs.reshape(-1, 1))), -1).reshape(steps, envs)
    rollout = {"obs": jnp.asarray(obs), "action": jnp.asarray(rng.integers(0, 2, (steps, envs)), jnp.int32),
               "reward": jnp.asarray(rng.normal(size=(steps, envs)), jnp.float32),
               "terminated": jnp.asarray(terminated), "truncated": jnp.asarray(truncated), "value": value,
               "final": jnp.asarray(final)}
    return rollout, jnp.asarray(next_obs)


@pytest.mark.parametrize("steps, envs", [(8, 8), (16, 4)])  # (16, 4): more truncations than one block of envs
def test_targets_bootstrap_from_final_observations_by_hand(steps, envs):
    config = dataclasses.replace(PROBE_CONFIG, num_envs=envs, rollout_steps=steps, num_minibatches=4)
    trainer = make_train(config, env=Probe("two_step", num_actions=2))
    params = trainer.init(jax.random.key(0)).params
    rollout, next_obs = _consistent_rollout(trainer, params, steps, envs, seed=steps)
    got = np.asarray(pqn.targets(trainer, common.hyperparams(config), params, rollout, next_obs))
    # The reference is the definition: every step bootstraps from a forward of its own final observation.
    v = np.asarray(jnp.max(trainer.network.apply(params, rollout["final"].reshape(-1, 1)), -1)).reshape(steps, envs)
    r, term, trunc = (np.asarray(rollout[k]) for k in ("reward", "terminated", "truncated"))
    gamma, lam = 0.5, 0.65
    expected = np.zeros((steps, envs))
    for e in range(envs):
        g_next = 0.0
        for t in reversed(range(steps)):
            if term[t, e]:
                g = r[t, e]
            elif trunc[t, e] or t == steps - 1:
                g = r[t, e] + gamma * v[t, e]
            else:
                g = r[t, e] + gamma * ((1 - lam) * v[t, e] + lam * g_next)
            expected[t, e] = g_next = g
    np.testing.assert_allclose(got, expected, rtol=1e-5, atol=1e-6)
    assert term.any() and trunc.any()
    assert trunc.sum() > envs or steps == 8  # the (16, 4) case values its truncations in several blocks


def _random_rollout(config, seed):
    """A rollout of the probes' one-number observations, drawn at random: what `pqn.learn` takes."""
    rng = np.random.default_rng(seed)
    shape = (config.rollout_steps, config.num_envs)
    return {"obs": jnp.asarray(rng.normal(size=(*shape, 1)), jnp.float32),
            "action": jnp.asarray(rng.integers(0, 2, shape), jnp.int32),
            "reward": jnp.asarray(rng.normal(size=shape), jnp.float32),
            "terminated": jnp.asarray(rng.random(shape) < 0.2), "truncated": jnp.zeros(shape, bool),
            "value": jnp.asarray(rng.normal(size=shape), jnp.float32),
            "final": jnp.asarray(rng.normal(size=(*shape, 1)), jnp.float32)}


def test_the_parameter_average_follows_each_gradient_step_and_never_steers_learning():
    config = dataclasses.replace(PROBE_CONFIG, num_epochs=1, num_minibatches=1)  # one gradient step a phase
    rollout = _random_rollout(config, seed=2)
    plain = make_train(config, env=Probe("two_step", num_actions=2))
    averaged = make_train(dataclasses.replace(config, params_ema=0.9), env=Probe("two_step", num_actions=2))
    start = averaged.init(jax.random.key(0))
    assert plain.init(jax.random.key(0)).ema_params is None
    learn = jax.jit(lambda trainer, state, rate: pqn.learn(
        trainer, dataclasses.replace(common.hyperparams(trainer.config), params_ema=rate), state, rollout)[0],
        static_argnums=0)
    after = learn(averaged, start, jnp.float32(0.9))
    # The learner's own step is the same with or without an average beside it.
    for a, b in zip(jax.tree.leaves(after.params), jax.tree.leaves(learn(plain, plain.init(jax.random.key(0)),
                                                                           jnp.float32(0.0)).params)):
        np.testing.assert_array_equal(a, b)
    for ema, before, new in zip(*(jax.tree.leaves(t) for t in (after.ema_params, start.params, after.params))):
        np.testing.assert_allclose(ema, 0.9 * before + 0.1 * new, rtol=1e-6, atol=1e-7)
    assert any(not np.allclose(b, n) for b, n in zip(jax.tree.leaves(start.params), jax.tree.leaves(after.params)))
    # Rate 0 (a sweep's member without averaging): the average is the last iterate, to the bit.
    at_zero = learn(averaged, start, jnp.float32(0.0))
    for ema, new in zip(jax.tree.leaves(at_zero.ema_params), jax.tree.leaves(at_zero.params)):
        np.testing.assert_array_equal(ema, new)
    assert after.policy_params is after.ema_params


def test_the_learning_rate_decays_linearly_over_the_runs_updates():
    hyper = common.hyperparams(dataclasses.replace(PROBE_CONFIG, learning_rate=2e-3, lr_decay=0.5))
    for done, rate in ((0.0, 2e-3), (0.5, 1.5e-3), (1.0, 1e-3), (2.0, 1e-3)):
        np.testing.assert_allclose(common.learning_rate(hyper, jnp.float32(done)), rate, rtol=1e-6)
    # Halfway through the run, full decay takes half steps: with plain SGD, a learning phase equals one
    # at half the rate without decay, from the same state and rollout (same shuffles).
    config = dataclasses.replace(PROBE_CONFIG, optimizer="sgd", max_grad_norm=0.0, num_epochs=1)
    trainer = make_train(config, env=Probe("two_step", num_actions=2))
    total_updates = config.iterations // config.rollout_steps * config.num_minibatches
    state = trainer.init(jax.random.key(0)).replace(updates=jnp.int32(total_updates // 2))
    rollout = _random_rollout(config, seed=1)
    learn = jax.jit(lambda hyper: pqn.learn(trainer, hyper, state, rollout)[0].params)
    decayed = learn(common.hyperparams(dataclasses.replace(config, learning_rate=3e-3, lr_decay=1.0)))
    halved = learn(common.hyperparams(dataclasses.replace(config, learning_rate=1.5e-3)))
    full = learn(common.hyperparams(dataclasses.replace(config, learning_rate=3e-3)))
    for a, b in zip(jax.tree.leaves(decayed), jax.tree.leaves(halved)):
        np.testing.assert_allclose(a, b, rtol=1e-5, atol=1e-7)
    assert any(not np.allclose(a, c) for a, c in zip(jax.tree.leaves(decayed), jax.tree.leaves(full)))


@pytest.mark.parametrize("overrides, field", [
    (dict(log_every=32), "log_every"),  # not whole rollouts of 8 envs x 8 steps
    (dict(num_minibatches=3), "num_minibatches"),  # 64 transitions do not split in 3
    (dict(q_lambda=1.5), "q_lambda"),
    (dict(algorithm="ppo"), "algorithm"),
    (dict(lr_decay=1.5), "lr_decay"),
    (dict(algorithm="dqn", lr_decay=0.5), "lr_decay"),
    (dict(params_ema=1.0), "params_ema"),
    (dict(params_ema=-0.1), "params_ema"),
    (dict(algorithm="dqn", params_ema=0.9), "params_ema"),
])
def test_bad_pqn_config_names_the_field(overrides, field):
    with pytest.raises(ValueError, match=f"TrainConfig.{field} must be"):
        dataclasses.replace(PROBE_CONFIG, **overrides)


def test_knobs_are_traced_inputs_so_one_program_trains_several_settings():
    # The two-step probe's Q(0) after training differs with the learning rate; trained side by side
    # under vmap, each member equals the run of a config carrying its rate, and one compile serves all.
    config = dataclasses.replace(PROBE_CONFIG, total_env_steps=512, log_every=512, checkpoint_every=512)
    env = Probe("two_step", num_actions=2)
    trainer = make_train(config, env=env)
    rates = (1e-3, 3e-3)
    hypers = jax.tree.map(lambda *x: jnp.stack(x), *[
        common.hyperparams(dataclasses.replace(config, learning_rate=r)) for r in rates])
    keys = jnp.stack([jax.random.key(0)] * len(rates))
    together, _ = jax.jit(jax.vmap(trainer.train))(keys, hypers)
    # vmapped products sum in another order than unbatched ones, and 64 Adam steps carry the rounding on;
    # the two rates' parameters differ by far more than that tolerance.
    for index, rate in enumerate(rates):
        alone, _ = jax.jit(make_train(dataclasses.replace(config, learning_rate=rate), env=env).train)(
            jax.random.key(0))
        for a, b in zip(jax.tree.leaves(alone.params), jax.tree.leaves(together.params)):
            np.testing.assert_allclose(a, b[index], rtol=1e-3, atol=5e-5)
    gap = max(float(np.max(np.abs(leaf[0] - leaf[1]))) for leaf in jax.tree.leaves(together.params))
    assert gap > 100 * 5e-5


def test_env_params_are_traced_inputs_too():
    # The observed probe's Q(obs) is reward_scale * obs: members given their own env params learn
    # their own scale in one program, as `python -m jaxplan.sweep --set env.FIELD=...` trains them.
    config = dataclasses.replace(PROBE_CONFIG, total_env_steps=2_048, log_every=2_048, checkpoint_every=2_048)
    trainer = make_train(config, env=Probe("observed", num_actions=2))
    scales = (1.0, 3.0)
    hypers = jax.tree.map(lambda *x: jnp.stack(x), *[
        common.hyperparams(config, ProbeParams(reward_scale=jnp.float32(s))) for s in scales])
    together, _ = jax.jit(jax.vmap(trainer.train))(jnp.stack([jax.random.key(0)] * len(scales)), hypers)
    q = jax.vmap(trainer.network.apply, in_axes=(0, None))(together.params, jnp.array([[-1.0], [1.0]]))
    for index, scale in enumerate(scales):
        np.testing.assert_allclose(q[index], scale * np.array([[-1.0, -1.0], [1.0, 1.0]]), atol=0.1 * scale)


# A ball world small enough to compile in seconds: the teacher's labels and its loss.
TEACHER_CONFIG = TrainConfig(algorithm="pqn", env="circle_crossing", num_envs=8, rollout_steps=4, num_epochs=1,
                             num_minibatches=2, conv_features=(4, 4, 4), hidden=16, layer_norm=True,
                             total_env_steps=64, log_every=32, checkpoint_every=64, eval_episodes=0,
                             teacher="velocity_obstacle", epsilon_end=1.0)


def test_teacher_loss_adds_the_margin_term_and_zero_weight_leaves_td_alone():
    trainer = make_train(TEACHER_CONFIG)
    rng = np.random.default_rng(0)
    batch = {"obs": jnp.asarray(rng.random((8, 80, 80, 3)), jnp.float32),
             "action": jnp.asarray(rng.integers(0, 9, 8), jnp.int32),
             "target": jnp.asarray(rng.normal(size=8), jnp.float32),
             "teacher_action": jnp.asarray(rng.integers(0, 9, 8), jnp.int32)}
    params = trainer.network.init(jax.random.key(0), batch["obs"][:1])
    q = trainer.network.apply(params, batch["obs"])
    td = np.asarray(batch["target"] - q[jnp.arange(8), batch["action"]])
    huber = np.where(np.abs(td) < 1, 0.5 * td**2, np.abs(td) - 0.5).mean()
    margin = np.mean([np.max(np.asarray(q[i]) + 0.5 * (np.arange(9) != int(batch["teacher_action"][i])))
                      - float(q[i, batch["teacher_action"][i]]) for i in range(8)])
    agreement = np.mean(np.argmax(np.asarray(q), -1) == np.asarray(batch["teacher_action"]))
    q_loss = jax.jit(lambda hyper, params, batch: pqn.q_loss(trainer, hyper, params, batch))
    for weight in (0.0, 2.0):
        hyper = common.hyperparams(dataclasses.replace(TEACHER_CONFIG, teacher_weight=weight))
        loss, (_, agree) = q_loss(hyper, params, batch)
        np.testing.assert_allclose(loss, huber + weight * margin, rtol=1e-5)
        np.testing.assert_allclose(agree, agreement)


def test_teacher_labels_the_true_state_and_teaching_raises_agreement():
    # The collect step and the learning phase compiled apart (cheaper than the whole run's scan) and
    # driven from Python. Epsilon 1 makes the behaviour uniform, so the taught run and the untaught
    # one (weight 0, the same compiled programs) see the same states; only the taught one learns.
    from jaxplan.evaluation.planners import PLANNERS

    # Four rollouts at a high learning rate: the gap in agreement was 0.31 to 0.44 over init keys 0, 1 and 2,
    # against 0.26 for sixteen rollouts at 3e-3, in under half the time.
    config = dataclasses.replace(TEACHER_CONFIG, num_epochs=4, learning_rate=1e-2)
    trainer = make_train(config)
    collect = jax.jit(lambda hyper, state, i: pqn.collect_step(trainer, hyper, state, i))
    learn = jax.jit(lambda hyper, state, rollout: pqn.learn(trainer, hyper, state, rollout))
    teacher = jax.jit(jax.vmap(PLANNERS["velocity_obstacle"], in_axes=(0, 0, None)))
    keys = jax.random.split(jax.random.key(0), config.num_envs)
    agreement = {}
    for weight in (0.0, 5.0):  # 4 rollouts of 8 envs x 4 steps, 4 passes over each
        hyper = common.hyperparams(dataclasses.replace(config, teacher_weight=weight))
        state = jax.jit(trainer.init)(jax.random.key(0))
        for first in range(0, 16, config.rollout_steps):
            steps = []
            for iteration in range(first, first + config.rollout_steps):
                before = state.env_state
                state, (transition, _) = collect(hyper, state, jnp.int32(iteration))
                if first == 0:  # the labels are the planner's actions on the state the observation shows
                    np.testing.assert_array_equal(transition["teacher_action"],
                                                  teacher(keys, before, trainer.env_params))
                steps.append(transition)
            state, metrics = learn(hyper, state, jax.tree.map(lambda *x: jnp.stack(x), *steps))
        agreement[weight] = float(metrics["teacher_agreement"])
    assert agreement[5.0] > agreement[0.0] + 0.1, agreement


@pytest.mark.parametrize("overrides, message", [
    (dict(teacher="oracle"), "TrainConfig.teacher must be empty or one of"),
    (dict(algorithm="dqn", teacher="velocity_obstacle", learning_starts=0), "TrainConfig.teacher must be empty unless"),
    (dict(teacher_weight=-1.0), "TrainConfig.teacher_weight must be >= 0"),
    (dict(teacher_margin=float("nan")), "TrainConfig.teacher_margin must be finite"),
])
def test_bad_teacher_config_names_the_field(overrides, message):
    with pytest.raises(ValueError, match=message):  # the planner's name is checked where the trainer is made
        make_train(dataclasses.replace(TEACHER_CONFIG, **overrides))


def test_targets_on_the_ball_world_equal_a_forward_of_every_final_observation():
    # Short episodes and random actions: the rollout holds collisions, goals cut short and truncations.
    config = TrainConfig(algorithm="pqn", env="crossing", env_overrides=(("max_steps", 6),), num_envs=8,
                         rollout_steps=16, num_epochs=1, num_minibatches=4, total_env_steps=128, log_every=128,
                         checkpoint_every=128, epsilon_end=1.0, epsilon_start=1.0, layer_norm=True,
                         conv_features=(8, 8, 8), hidden=32, eval_episodes=0)
    trainer = make_train(config)
    hyper = common.hyperparams(config)

    @jax.jit
    def rollout_and_targets(key):
        state = trainer.init(key)
        iterations = jnp.arange(config.rollout_steps, dtype=jnp.int32)
        state, (rollout, _) = jax.lax.scan(functools.partial(pqn.collect_step, trainer, hyper), state, iterations)
        got = pqn.targets(trainer, hyper, state.params, rollout, state.obs)
        # Today's definition: render every step's final state, forward every one.
        final_obs = jax.vmap(trainer.observe_final, in_axes=(0, None))(rollout["final"], trainer.env_params)
        v_t = jax.lax.map(lambda obs: jnp.max(trainer.network.apply(state.params, obs), -1), final_obs)
        discount_t = hyper.gamma * (1.0 - rollout["terminated"].astype(jnp.float32))
        lambda_t = hyper.q_lambda * (1.0 - rollout["truncated"].astype(jnp.float32))
        expected = jax.vmap(losses.lambda_returns, in_axes=1, out_axes=1)(rollout["reward"], discount_t, v_t, lambda_t)
        # And the acting values are those of the observations acted on.
        acted = jax.lax.map(lambda obs: jnp.max(trainer.network.apply(state.params, obs), -1), rollout["obs"])
        return got, expected, rollout["terminated"], rollout["truncated"], rollout["value"], acted

    got, expected, terminated, truncated, value, acted = jax.tree.map(np.asarray, rollout_and_targets(
        jax.random.key(3)))
    assert terminated.sum() >= 1 and truncated.sum() > config.num_envs  # several blocks of truncations
    np.testing.assert_allclose(value, acted, rtol=1e-6, atol=1e-6)
    np.testing.assert_allclose(got, expected, rtol=1e-5, atol=1e-5)
