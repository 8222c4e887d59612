"""The trainer's typed configuration: every knob of a run, checked before anything is traced (presets: `presets`)."""

from __future__ import annotations

import dataclasses
import json
import math
import os


def knob(default, help: str):
    """A config field with its help text, which `--help` and the docs read from the field's metadata."""
    return dataclasses.field(default=default, metadata={"help": help})


@dataclasses.dataclass(frozen=True)
class TrainConfig:
    """Every knob of a run; `python -m jaxplan.train --help` lists them as flags.

    Counts are in environment steps (one step of one environment) unless named otherwise.
    `algorithm` picks the learner: "dqn" reads the replay fields (buffer_size, batch_size,
    learning_starts, env_steps_per_update, n_step, double_dqn, target_*), "pqn" the rollout
    fields (rollout_steps, num_epochs, num_minibatches, q_lambda); the rest are shared.
    """

    algorithm: str = knob("dqn", "'dqn' (replay and a target network) or 'pqn' (online Q(lambda) over parallel envs)")
    env: str = knob("crossing", "a name from jaxplan.registered(), or gymnax:<id> for a gymnax env")
    env_overrides: tuple = knob((), "EnvParams fields changed from the env's registered values, (name, value) pairs")
    num_envs: int = knob(16, "environments stepped in parallel")
    total_env_steps: int = knob(200_000, "length of the run")
    learning_starts: int = knob(10_000, "env steps of random-ish play before the first update")
    env_steps_per_update: int = knob(8, "one gradient update per this many env steps (the paper: 4)")
    buffer_size: int = knob(100_000, "replay capacity in transitions (the paper's 200,000)")
    batch_size: int = knob(32, "transitions per update (the paper's 32)")
    gamma: float = knob(0.97, "discount per step")
    n_step: int = knob(1, "n-step returns; 1 is plain Q-learning")
    learning_rate: float = knob(5e-4, "optimiser step size")
    lr_decay: float = knob(0.0, "pqn: share of learning_rate shed linearly over the run's updates (1: to zero "
                                "at the end, PQN's LR_LINEAR_DECAY; 0: constant)")
    params_ema: float = knob(0.0, "pqn: keep a Polyak average of the parameters, ema <- params_ema * ema + "
                                   "(1 - params_ema) * params after every gradient step, as the greedy policy "
                                   "that is saved and evaluated; 0: none (the last iterate)")
    optimizer: str = knob("adam", "'adam', 'radam' (PQN's) or 'sgd' (the paper's)")
    max_grad_norm: float = knob(10.0, "global-norm gradient clipping; 0 turns it off")
    loss: str = knob("huber", "'huber' or 'squared' (the paper's)")
    double_dqn: bool = knob(True, "the online net picks the bootstrap action, the target net values it")
    dueling: bool = knob(False, "value + advantage head")
    layer_norm: bool = knob(False, "LayerNorm after every hidden layer of the Q-network (PQN's)")
    target_update_period: int = knob(500, "updates between hard target copies (used when target_tau is 1)")
    target_tau: float = knob(1.0, "< 1: Polyak averaging with this rate after every update")
    rollout_steps: int = knob(32, "pqn: steps of every env between learning phases")
    num_epochs: int = knob(2, "pqn: passes over each rollout")
    num_minibatches: int = knob(8, "pqn: gradient steps per pass; the minibatch is num_envs * rollout_steps / this")
    q_lambda: float = knob(0.65, "pqn: lambda of the Q(lambda) targets; 0 is one-step Q-learning")
    teacher: str = knob("", "pqn: a planner of jaxplan.evaluation.planners.PLANNERS labels every collected step "
                            "from the true state, and a large-margin loss teaches its action (training only; the "
                            "policy never reads the truth); empty: none")
    teacher_weight: float = knob(1.0, "pqn: the teacher's loss relative to the TD loss; 0 keeps the labels unused")
    teacher_margin: float = knob(0.5, "pqn: the lead, in Q units, the taught action's value is pushed to")
    epsilon_start: float = knob(1.0, "exploration rate at the first step")
    epsilon_end: float = knob(0.02, "exploration rate once the decay is over")
    epsilon_fraction: float = knob(0.25, "share of total_env_steps over which epsilon decays linearly")
    conv_features: tuple[int, ...] = knob((32, 64, 64), "Nature-DQN torso")
    hidden: int = knob(512, "the first dense layer")
    mlp_features: tuple[int, ...] = knob((256, 256), "the MLP's layer widths, for flat observations (gymnax envs)")
    conv_impl: str = knob("auto", "'patches' (CPU-fast), 'xla', or 'auto' (patches on CPU only)")
    compute_dtype: str = knob("auto", "the Q-network's torso: 'float32', 'bfloat16', or 'auto' (float32 on CPU only)")
    seed: int = knob(0, "root of the training keys")
    num_seeds: int = knob(1, "seeds trained side by side in one program (vmap)")
    log_every: int = knob(10_000, "env steps per compiled chunk: logging, progress and checkpoints happen between")
    checkpoint_every: int = knob(50_000, "env steps; a multiple of log_every")
    keep_params: int = knob(3, "params files kept (the newest) beside the 3 checkpoints; 0 keeps every save, "
                               "so a save can be chosen on validation (python -m studies.ablations.greedy_curve)")
    init_params: str = knob("", "a run folder whose latest parameters start the network, member for member (a "
                                "fine-tune: the same torso and member count; the optimiser starts fresh); empty: a "
                                "fresh init")
    eval_episodes: int = knob(1_000, "greedy validation episodes per scenario at the end (jaxplan.evaluation.splits)")
    run_dir: str = knob("", "empty: runs/<env>-<time>")

    def __post_init__(self) -> None:
        _validate(self)

    @property
    def iterations(self) -> int:
        """Vectorised env steps (each one step of every env) in the run."""
        return self.total_env_steps // self.num_envs

    @property
    def chunk_iterations(self) -> int:
        return self.log_every // self.num_envs

    @property
    def warmup_iterations(self) -> int:
        return -(-self.learning_starts // self.num_envs)

    @property
    def updates_per_iteration(self) -> int:
        return max(1, self.num_envs // self.env_steps_per_update)

    @property
    def iterations_per_update(self) -> int:
        return max(1, self.env_steps_per_update // self.num_envs)


def read_config(run_dir: str) -> TrainConfig:
    """The TrainConfig a run folder was started with (its config.json)."""
    with open(os.path.join(run_dir, "config.json")) as f:
        saved = json.load(f)
    retired = {"eval_seed"}  # fields of earlier versions that no longer mean anything
    return config_from_dict({k: v for k, v in saved.items() if k not in retired}, source=os.path.join(run_dir,
                                                                                                     "config.json"))


def json_tuples(value):
    """JSON's lists as the config's tuples, nested ones included."""
    return tuple(json_tuples(v) for v in value) if isinstance(value, list | tuple) else value


def config_from_dict(values: dict, source: str = "config") -> TrainConfig:
    """A TrainConfig from a dict of field values (a run's config.json, a --config file), with one-line
    errors for unknown fields and values of the wrong type."""
    fields = {field.name: field for field in dataclasses.fields(TrainConfig)}
    unknown = sorted(set(values) - set(fields))
    if unknown:
        raise ValueError(f"{source}: unknown TrainConfig field(s) {unknown}; see python -m jaxplan.train --help")
    typed = {}
    for name, value in values.items():
        value = json_tuples(value)
        default = fields[name].default
        kind = type(default)
        if kind is float and isinstance(value, int) and not isinstance(value, bool):
            value = float(value)
        if not isinstance(value, kind) or (kind is int and isinstance(value, bool)):
            raise ValueError(f"{source}: TrainConfig.{name} must be of type {kind.__name__}, got {value!r}")
        typed[name] = value
    return TrainConfig(**typed)


def require(config: TrainConfig, ok: bool, field: str, allowed: str) -> None:
    """ValueError naming the field, its allowed range and its value, unless `ok`."""
    if not ok:
        raise ValueError(f"TrainConfig.{field} must be {allowed}, got {getattr(config, field)!r}")


def _validate(config: TrainConfig) -> None:
    """ValueError naming the field and its allowed range: every check the fields allow alone. The names
    that refer to the rest of the project (env, teacher, and the split roots a seed must avoid) are checked
    where a trainer is made (`jaxplan.agents.common.check_names`), so this module imports none of it."""

    def need(ok: bool, field: str, allowed: str) -> None:
        require(config, ok, field, allowed)

    for field in dataclasses.fields(TrainConfig):  # counts and sizes reach the device as int32
        value = getattr(config, field.name)
        if type(field.default) is int and isinstance(value, int) and not isinstance(value, bool):
            need(-2**31 < value < 2**31, field.name, "an integer below 2**31 (the device counts in int32)")

    for field in ("num_envs", "total_env_steps", "env_steps_per_update", "buffer_size", "batch_size", "n_step",
                  "target_update_period", "rollout_steps", "num_epochs", "num_minibatches", "num_seeds",
                  "log_every", "checkpoint_every", "hidden"):
        need(isinstance(getattr(config, field), int) and getattr(config, field) >= 1, field, "an integer >= 1")
    need(config.learning_starts >= 0, "learning_starts", ">= 0")
    need(config.eval_episodes >= 0, "eval_episodes", ">= 0")
    need(0.0 < config.gamma <= 1.0, "gamma", "in (0, 1]")
    for field in ("gamma", "learning_rate", "max_grad_norm", "target_tau", "epsilon_start", "epsilon_end",
                  "epsilon_fraction", "q_lambda", "teacher_weight", "teacher_margin", "lr_decay", "params_ema"):
        need(math.isfinite(getattr(config, field)), field, "finite")
    need(config.learning_rate > 0, "learning_rate", "> 0")
    need(config.max_grad_norm >= 0, "max_grad_norm", ">= 0")
    need(0.0 < config.target_tau <= 1.0, "target_tau", "in (0, 1]")
    for field in ("epsilon_start", "epsilon_end"):
        need(0.0 <= getattr(config, field) <= 1.0, field, "in [0, 1]")
    need(0.0 < config.epsilon_fraction <= 1.0, "epsilon_fraction", "in (0, 1]")
    need(config.algorithm in ("dqn", "pqn"), "algorithm", "'dqn' or 'pqn'")
    need(config.optimizer in ("adam", "radam", "sgd"), "optimizer", "'adam', 'radam' or 'sgd'")
    need(0.0 <= config.q_lambda <= 1.0, "q_lambda", "in [0, 1]")
    need(config.teacher_weight >= 0, "teacher_weight", ">= 0")
    need(config.teacher_margin >= 0, "teacher_margin", ">= 0")
    need(0.0 <= config.lr_decay <= 1.0, "lr_decay", "in [0, 1]")
    need(config.lr_decay == 0.0 or config.algorithm == "pqn", "lr_decay", "0 with algorithm 'dqn' (PQN's option)")
    need(0.0 <= config.params_ema < 1.0, "params_ema", "in [0, 1)")
    need(config.params_ema == 0.0 or config.algorithm == "pqn", "params_ema", "0 with algorithm 'dqn' (PQN's option)")
    need(config.loss in ("huber", "squared"), "loss", "'huber' or 'squared'")
    need(config.conv_impl in ("auto", "patches", "xla"), "conv_impl", "'auto', 'patches' or 'xla'")
    need(config.compute_dtype in ("auto", "float32", "bfloat16"), "compute_dtype", "'auto', 'float32' or 'bfloat16'")
    need(len(config.conv_features) == 3 and all(f >= 1 for f in config.conv_features), "conv_features",
         "three positive widths (the paper's three conv layers)")
    need(all(isinstance(pair, tuple) and len(pair) == 2 and isinstance(pair[0], str) for pair in config.env_overrides),
         "env_overrides", "(name, value) pairs of EnvParams fields")
    need(len(config.mlp_features) >= 1 and all(f >= 1 for f in config.mlp_features), "mlp_features",
         "one or more positive widths")
    need(config.log_every % config.num_envs == 0, "log_every", f"a multiple of num_envs ({config.num_envs})")
    need(config.total_env_steps % config.log_every == 0, "total_env_steps",
         f"a multiple of log_every ({config.log_every})")
    need(config.checkpoint_every % config.log_every == 0, "checkpoint_every",
         f"a multiple of log_every ({config.log_every})")
    need(config.keep_params >= 0, "keep_params", ">= 0 (0 keeps every params file)")
    if config.algorithm == "pqn":
        rollout = config.num_envs * config.rollout_steps
        need(config.log_every % rollout == 0, "log_every",
             f"a multiple of num_envs * rollout_steps ({rollout}) with algorithm 'pqn'")
        need(rollout % config.num_minibatches == 0, "num_minibatches",
             f"a divisor of num_envs * rollout_steps ({rollout})")
    else:  # the replay's fields; PQN has no replay
        need(config.learning_starts < config.total_env_steps, "learning_starts",
             f"< total_env_steps ({config.total_env_steps}), or no update would run")
        k, n = config.env_steps_per_update, config.num_envs
        need(k % n == 0 or n % k == 0, "env_steps_per_update", f"a divisor or a multiple of num_envs ({n})")
        need(config.batch_size <= config.buffer_size, "batch_size", f"<= buffer_size ({config.buffer_size})")
        need(config.buffer_size % n == 0, "buffer_size", f"a multiple of num_envs ({n})")
        need(config.buffer_size // n > config.n_step + 1, "buffer_size",
             f"more than (n_step + 1) * num_envs ({(config.n_step + 1) * n})")
    need(isinstance(config.seed, int) and 0 <= config.seed < 2**31, "seed", "an integer in [0, 2**31)")
    need(config.total_env_steps // config.num_envs < 2**31, "total_env_steps",
         f"below 2**31 * num_envs ({2**31 * config.num_envs:.3g}): the step counter is int32")
    if config.teacher:
        need(config.algorithm == "pqn", "teacher", "empty unless algorithm is 'pqn' (DQN's replay keeps no labels)")
        need(not config.env.startswith("gymnax:"), "teacher", "empty for a gymnax env (planners read the ball world)")
