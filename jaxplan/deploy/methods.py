"""What a `--policy` names, as a method of the comparison (`jaxplan.evaluation.suite.Method`).

A policy is a planner of `jaxplan.evaluation.planners.PLANNERS`, a run folder of `python -m jaxplan.train`
(its latest save, greedy), or `pretrained:NAME`, a policy shipped with the package
(`jaxplan.deploy.pretrained`). A run's member is an index, `ensemble` (the argmax of every member's mean
Q) or `chosen` (the member its own validation check ranks first: the choice never reads the test split).
"""

from __future__ import annotations

import json
import os

from jaxplan.deploy import pretrained, run_policy
from jaxplan.evaluation import planners, rollouts, selection
from jaxplan.evaluation.suite import Method, planner_method
from jaxplan.world.params import SENSOR_FIELDS

CHOSEN = "chosen"


def resolve_member(run_dir: str, member: int | str) -> int | str:
    """A run's member index for `member`; `chosen` reads the run's end-of-run validation check (eval.json)."""
    if member != CHOSEN:
        return member
    path = os.path.join(run_dir, "eval.json")
    if not os.path.isfile(path):
        raise ValueError(f"--seed-index chosen needs the run's validation check {path}; give an index instead")
    with open(path) as f:
        return selection.chosen_seed(json.load(f))


def learned_method(run_dir: str, seed_index: int | str = 0, **network: str) -> Method:
    """The greedy policy of a training run's latest save (member `seed_index` of the run, `ensemble` for the
    argmax of every member's mean Q, `chosen` for the member its validation check ranks first); `network`
    may set `conv_impl` and `compute_dtype` (`jaxplan.deploy.run_policy.load`)."""
    seed_index = resolve_member(run_dir, seed_index)
    run = run_policy.load(run_dir, seed_index, **network)
    config, trainer = run.config, run.trainer
    name = os.path.basename(os.path.normpath(run_dir))
    label = f"{config.algorithm}:{name}"
    if run.members > 1:  # the members of one run are told apart, or their columns would overwrite each other
        label += "/" + (seed_index if seed_index == run_policy.ENSEMBLE else f"seed{seed_index}")
    acting = rollouts.ensemble_q_policy if seed_index == run_policy.ENSEMBLE else rollouts.greedy_q_policy
    height, width, channels = trainer.env.observation_space(trainer.env_params).shape
    sensor = tuple((name, value) for name, value in config.env_overrides if name in SENSOR_FIELDS)
    return Method(label, f"{height}x{width}x{channels} image",
                  lambda network_params, _: acting(trainer.network, network_params), run.params,
                  {"run_dir": run_dir, "env_steps": run.step, "train_wall_s": run.wall_s, "trained_on": config.env,
                   "algorithm": config.algorithm, "seed_index": seed_index, "members": run.members,
                   "average": run.average,  # the Polyak average was played (params_ema/), not the last iterate
                   "conv_impl": config.conv_impl, "compute_dtype": config.compute_dtype,
                   **({"sensor": dict(sensor)} if sensor else {})},
                  sensor)


def run_folder(spec: str, flag: str = "--policy") -> str | None:
    """The run folder `spec` names (a path, or `pretrained:NAME`'s packaged folder); None for a planner."""
    if spec in planners.PLANNERS:
        return None
    if spec.startswith(pretrained.PREFIX):
        return pretrained.folder(spec.removeprefix(pretrained.PREFIX))
    if os.path.isfile(os.path.join(spec, "config.json")):
        return spec
    raise ValueError(f"{flag} {spec!r} is not a run folder (no config.json), a planner "
                     f"({', '.join(planners.PLANNERS)}) "
                     f"or pretrained:NAME ({', '.join(pretrained.NAMES)})")


def parse_policy(spec: str, seed_index: int | str = 0, **network: str) -> Method:
    """The method `spec` names: a planner, a run's member `seed_index`, or a pretrained policy."""
    folder = run_folder(spec)
    if folder is None:
        return planner_method(spec)
    method = learned_method(folder, seed_index, **network)
    if spec.startswith(pretrained.PREFIX):  # labelled by its name, not by the folder inside the package
        method = method._replace(label=spec, source={**method.source, "run_dir": spec})
    return method


def parse_policies(spec: str, seed_index: int | str, **network: str) -> list[Method]:
    """`spec` as methods: a planner, or a run's member `seed_index` (every member for "all")."""
    if seed_index != "all":
        return [parse_policy(spec, seed_index, **network)]
    if spec in planners.PLANNERS:
        return [planner_method(spec)]
    first = parse_policy(spec, 0, **network)
    return [first] + [parse_policy(spec, i, **network) for i in range(1, first.source["members"])]
