"""A sweep: a grid of settings of the traced knobs trained in one program, scored on validation.

    python -m jaxplan.sweep --preset pqn --set learning_rate=1e-4,3e-4,1e-3 --set gamma=0.97,0.99
    python -m jaxplan.sweep --resume sweeps/pqn-20261215-140000

Every `--set` names a field of `jaxplan.agents.common.Hyperparams` (learning rate, gamma,
lambda, the epsilon schedule, target rate) or, as `env.FIELD`, a traced field of the env's
`EnvParams` (reward weights, obstacle speeds, ...): those are inputs of the compiled scan, so the
grid's settings x `--num-seeds` seeds train side by side under `jax.vmap` with one compile.
Every setting is scored on the same validation episodes, drawn with the registered params. Every other
flag of `python -m jaxplan.train` sets the shared config
(`jaxplan sweep`, `jaxplan.cli.sweep`). The sweep folder holds the run as
`python -m jaxplan.train` writes it (members indexed as seeds; `sweep.json` maps them to
settings), one folder per setting under `settings/` (its config, metrics and validation
check), and `summary.md` / `summary.json`: each setting's greedy validation success, mean over
seeds, best first. Only the validation split is read.
"""

from __future__ import annotations

import dataclasses
import itertools
import json
import os
from typing import Any

import jax
import jax.numpy as jnp
import numpy as np

from jaxplan.agents import seed_keys
from jaxplan.agents.common import TRACED_FIELDS, Hyperparams, hyperparams
from jaxplan.agents.config import TrainConfig
from jaxplan.training import metrics
from jaxplan.world.params import STATIC_FIELDS, EnvParams

ENV_PREFIX = "env."


def env_fields() -> tuple[str, ...]:
    """The EnvParams fields a sweep may set: the traced ones (static fields change shapes)."""
    return tuple(name for name in EnvParams.__dataclass_fields__ if name not in STATIC_FIELDS)


def parse_set(text: str) -> tuple[str, list[float]]:
    """`name=v1,v2,...` -> (name, values); ValueError naming what is wrong."""
    name, sep, values = text.partition("=")
    field = name.removeprefix(ENV_PREFIX)
    known = field in env_fields() if name.startswith(ENV_PREFIX) else name in TRACED_FIELDS
    if not sep or not known:
        raise ValueError(f"--set takes NAME=V1,V2,... with NAME one of {', '.join(TRACED_FIELDS)}, or env.FIELD "
                         f"with FIELD a traced EnvParams field ({', '.join(env_fields())}), got {text!r}")
    try:
        return name, [float(v) for v in values.split(",")]
    except ValueError:
        raise ValueError(f"--set {name}: values must be numbers separated by commas, got {values!r}") from None


def _split(setting: dict) -> tuple[dict, dict]:
    """(TrainConfig fields, EnvParams fields) of one setting."""
    config_fields = {k: v for k, v in setting.items() if not k.startswith(ENV_PREFIX)}
    return config_fields, {k.removeprefix(ENV_PREFIX): v for k, v in setting.items() if k.startswith(ENV_PREFIX)}


def _env_params(env_params: Any, fields: dict) -> Any:
    """The env params with `fields` replaced, checked by EnvParams' own validation (integer fields stay integers)."""
    if fields and not isinstance(env_params, EnvParams):
        raise ValueError(f"--set env.FIELD needs a ball-world env (EnvParams), got {type(env_params).__name__}")
    kinds = {name: type(getattr(env_params, name)) for name in fields}
    return dataclasses.replace(env_params, **{name: kinds[name](value) for name, value in fields.items()})


def grid(config: TrainConfig, sets: list[tuple[str, list[float]]], env_params: Any) -> list[dict[str, float]]:
    """Every combination of the values, each checked by TrainConfig's and EnvParams' own validation."""
    names = [name for name, _ in sets]
    if len(set(names)) != len(names):
        raise ValueError(f"--set: each field once, got {names}")
    settings = [dict(zip(names, values)) for values in itertools.product(*(v for _, v in sets))]
    for setting in settings:
        config_fields, params_fields = _split(setting)
        dataclasses.replace(config, **config_fields)
        _env_params(env_params, params_fields)
    return settings


def member_inputs(config: TrainConfig, settings: list[dict], env_params: Any) -> tuple[jax.Array, Hyperparams]:
    """Keys and knobs of every member, setting-major: each setting gets the same seeds, so
    settings differ only in their knobs (common random numbers). Env params go in only when a
    setting names one, so a sweep of learner knobs alone compiles the program a run does."""
    with_env = any(_split(s)[1] for s in settings)
    hypers = []
    for setting in settings:
        config_fields, params_fields = _split(setting)
        params = _env_params(env_params, params_fields) if with_env else None
        hypers += [hyperparams(dataclasses.replace(config, **config_fields), params)] * config.num_seeds
    keys = jnp.concatenate([seed_keys(config)] * len(settings))
    return keys, jax.tree.map(lambda *leaves: jnp.stack([jnp.asarray(leaf) for leaf in leaves]), *hypers)


def keep_average_if_swept(config: TrainConfig, sets: list[tuple[str, list[float]]]) -> TrainConfig:
    """Whether the state keeps a parameter average is static, its rate traced: a sweep that sets a non-zero
    params_ema keeps one for every member (a member at 0 averages nothing: its average is its last iterate)."""
    rates = [value for name, values in sets if name == "params_ema" for value in values]
    if config.params_ema == 0 and any(rate > 0 for rate in rates):
        return dataclasses.replace(config, params_ema=max(rates))
    return config


def label(setting: dict) -> str:
    return ",".join(f"{name}={value:g}" for name, value in setting.items()) or "config"


def write_outputs(sweep_dir: str, config: TrainConfig, settings: list[dict], results: dict) -> list[dict]:
    """Per-setting folders and the summary; the summary's rows, best first."""
    rows = metrics.read_metrics(sweep_dir)
    seeds, summary = config.num_seeds, []
    for index, setting in enumerate(settings):
        members = range(index * seeds, (index + 1) * seeds)
        folder = os.path.join(sweep_dir, "settings", label(setting))
        os.makedirs(folder, exist_ok=True)
        config_fields, params_fields = _split(setting)
        with open(os.path.join(folder, "config.json"), "w") as f:
            json.dump(dataclasses.asdict(dataclasses.replace(config, **config_fields)), f, indent=2)
        if params_fields:  # what the setting changed in the env's params (validation used the registered ones)
            with open(os.path.join(folder, "env_params.json"), "w") as f:
                json.dump(params_fields, f, indent=2)
        own = [{**r, "seed": r["seed"] - index * seeds} for r in rows if r["seed"] in members]
        metrics.write_metrics(folder, own)
        evaluation = {k: v for k, v in results.items() if not k.startswith("seed_")}
        evaluation.update({f"seed_{m - index * seeds}": results[f"seed_{m}"] for m in members})
        with open(os.path.join(folder, "eval.json"), "w") as f:
            json.dump(evaluation, f, indent=2)
        scenarios = sorted({s for m in members for s in results[f"seed_{m}"]})
        success = {s: float(np.mean([results[f"seed_{m}"][s]["success_rate"] for m in members])) for s in scenarios}
        summary.append({"setting": setting, "label": label(setting), "validation_success": success,
                        "mean_success": float(np.mean(list(success.values()))) if success else float("nan")})
    summary.sort(key=lambda r: -r["mean_success"] if np.isfinite(r["mean_success"]) else np.inf)
    with open(os.path.join(sweep_dir, "summary.json"), "w") as f:
        json.dump({"split": "validation", "num_seeds": seeds, "rows": summary}, f, indent=2)
    scenarios = sorted({s for r in summary for s in r["validation_success"]})
    lines = [f"Greedy success on the validation split, mean over {seeds} seed(s), best first.", "",
             "| setting | " + " | ".join(scenarios) + " | mean |", "|" + "---|" * (len(scenarios) + 2)]
    for r in summary:
        cells = [f"{100 * r['validation_success'][s]:.1f}" for s in scenarios]
        lines.append(f"| {r['label']} | " + " | ".join(cells) + f" | {100 * r['mean_success']:.1f} |")
    with open(os.path.join(sweep_dir, "summary.md"), "w") as f:
        f.write("\n".join(lines) + "\n")
    return summary
