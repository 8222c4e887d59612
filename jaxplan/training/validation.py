"""A run's end-of-run check: its greedy policy on the validation split of what it trained on (eval.json)."""

from __future__ import annotations

from typing import Any

import jax

from jaxplan.agents import Trainer
from jaxplan.evaluation import rollouts, splits
from jaxplan.training import program_cache
from jaxplan.world.environment import Environment
from jaxplan.world.registry import evaluation_suite, make


def evaluation_scenarios(trainer: Trainer) -> dict[str, tuple[Any, Any]]:
    """What the end-of-run check evaluates, by name: the env trained on, or every suite scenario
    (with its registered params and the run's env_overrides, its sensing noise among them) for the mixture."""
    if trainer.config.env == "mixture":
        return {name: make(name, **dict(trainer.config.env_overrides)) for name in evaluation_suite()}
    return {trainer.config.env: (trainer.env, trainer.env_params)}


def greedy_rollout(trainer: Trainer, env: Any, env_params: Any, episodes: int):
    """Jitted `(params of one seed, key) -> EpisodeStats` of the trainer's greedy policy on `episodes` episodes."""
    return jax.jit(lambda p, key: rollouts.rollout(env, env_params, rollouts.greedy_q_policy(trainer.network, p),
                                                   key, episodes))


def evaluate_policy(trainer: Trainer, params: Any, episodes: int) -> dict:
    """Greedy rates with intervals and the comparison's means on validation episodes, per seed
    (`params` stacked over seeds) and scenario: {"seed_0": {scenario: summary}, ...}.

    The validation split (`jaxplan.evaluation.splits`): what a run is judged by while it is designed.
    Final figures come from `python -m jaxplan.evaluate --split test`.
    """
    seeds = jax.tree.leaves(params)[0].shape[0]
    results: dict[str, dict] = {f"seed_{seed}": {} for seed in range(seeds)}
    if episodes == 0:
        return results
    if not isinstance(trainer.env, Environment):  # not the ball world: greedy returns, no success flags
        return _evaluate_returns(trainer, params, episodes, results)
    for scenario, (env, env_params) in evaluation_scenarios(trainer).items():
        key = splits.scenario_key("validation", scenario)
        first = jax.tree.map(lambda x: x[0], params)
        rollout = program_cache.compile(greedy_rollout(trainer, env, env_params, episodes).lower(first, key))
        for seed in range(seeds):
            stats = rollout(jax.tree.map(lambda x, s=seed: x[s], params), key)
            results[f"seed_{seed}"][scenario] = rollouts.summarise(stats, dt=float(env_params.dt))
    return results


def _evaluate_returns(trainer: Trainer, params: Any, episodes: int, results: dict) -> dict:
    env, env_params, name = trainer.env, trainer.env_params, trainer.config.env
    max_steps = int(getattr(env_params, "max_steps_in_episode", 0) or getattr(env_params, "max_steps", 0) or 10_000)
    rollout = jax.jit(lambda p, key: rollouts.episode_returns(
        env, env_params, lambda obs: jax.numpy.argmax(trainer.network.apply(p, obs), -1), key, episodes, max_steps))
    for seed in range(len(results)):
        seed_params = jax.tree.map(lambda x, s=seed: x[s], params)
        returns, lengths = rollout(seed_params, splits.scenario_key("validation", name))
        results[f"seed_{seed}"][name] = rollouts.summarise_returns(returns, lengths)
    return results
