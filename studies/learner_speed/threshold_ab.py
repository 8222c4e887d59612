"""Wall time to 95% greedy success on crossing's validation episodes, compile included (issue 33's
time-to-threshold bar): a screen of pqn-preset variants on this checkout, and the chosen one against
a baseline checkout's preset in one run.

    python studies/learner_speed/threshold_ab.py screen            # seeds 0-2, every CANDIDATES entry
    git worktree add /tmp/base 4bb3db5
    python studies/learner_speed/threshold_ab.py confirm --baseline /tmp/base --candidate NAME  # seeds 3-5

Each learner runs in a fresh process that imports jaxplan from one checkout (PYTHONPATH). It builds
the trainer, compiles its init and a chunk of 5,120 env steps (whole rollouts), and trains each seed
in turn; after every chunk the greedy policy plays the 200 validation episodes of crossing
(`jaxplan.evaluation.splits`), outside the timed part. A seed's time to threshold is the setup
(trainer, init and chunk compiled: what a user's first run pays before its first env step) plus
its training wall time up to the first chunk at or above 95%; both parts are kept apart in the
record. A setting's figure is the median over its seeds, None unless every seed reached 95% within
`--max-env-steps`.

The rule, fixed before the screen ran: the candidate with the lowest median time to threshold
(compile included) over seeds 0-2, among those whose every seed reached it, is chosen; if it is
not at least 10% below the preset's `preset` entry in the same screen, the preset stays. The
confirmation then trains the chosen setting and the baseline's preset on fresh seeds (3-5),
alternating checkouts, so the reported ratio is not the screen's best-of-many: cold (nothing compiled
before, the bar) and warm (a second run of the config: this checkout's program cache against the
baseline with JAX's persistent compilation cache, each filled by an untimed first run).
Writes studies/learner_speed/threshold_screen.json or threshold_ab.json.
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import statistics
import subprocess
import sys
import tempfile

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
sys.path.insert(0, ROOT)

CANDIDATES: dict[str, dict] = {
    "preset": {},
    "epsilon-5k": {"epsilon_fraction": 0.05},
    "epsilon-5k-lr-1e-3": {"epsilon_fraction": 0.05, "learning_rate": 1e-3},
    "minibatch-16": {"num_minibatches": 32},
    "epsilon-5k-minibatch-16": {"epsilon_fraction": 0.05, "num_minibatches": 32},
    "ema-0.99": {"params_ema": 0.99},
}
"""Overrides of the pqn preset: a shorter exploration phase (epsilon over 5,120 env steps instead of
10,240), a larger step, twice the gradient steps at the same per-sample work (minibatches of 16),
and a Polyak average of the parameters as the greedy policy (a steadier curve)."""

# Run in the child, on either checkout (4bb3db5 kept TrainConfig and PRESETS in jaxplan.config).
CHILD = """
import json, sys, time
start = time.perf_counter()
import jax, jax.numpy as jnp, numpy as np
from jaxplan.agents import make_train
from jaxplan.evaluation import rollouts, splits
try:
    from jaxplan.agents.config import TrainConfig
    from jaxplan.agents.presets import PRESETS
except ImportError:
    from jaxplan.config import PRESETS, TrainConfig
overrides, seeds = json.loads(sys.argv[1]), [int(s) for s in sys.argv[2].split(",")]
max_env_steps, threshold, episodes = int(sys.argv[3]), float(sys.argv[4]), int(sys.argv[5])
try:  # the CLI's way of compiling where the checkout has one: through its cache of compiled programs
    from jaxplan.training.program_cache import compile as compile_program
except ImportError:
    compile_program = lambda lowered: lowered.compile()
imported = time.perf_counter()
config = TrainConfig(**{**PRESETS["pqn"], "eval_episodes": 0, **overrides})
trainer = make_train(config)
chunk = config.chunk_iterations
init = compile_program(jax.jit(trainer.init).lower(jax.random.key(0)))
state = init(jax.random.key(0))
run = compile_program(jax.jit(lambda s, first: trainer.run(s, first, chunk)[0]).lower(state, jnp.int32(0)))
jax.block_until_ready(state)
setup_s = time.perf_counter() - imported
policy_params = lambda s: getattr(s, "policy_params", s.params)
play = jax.jit(lambda p: rollouts.rollout(trainer.env, trainer.env_params, rollouts.greedy_q_policy(trainer.network, p),
                                          splits.scenario_key("validation", config.env), episodes).success)
out = {"import_s": imported - start, "setup_s": setup_s, "seeds": []}
for seed in seeds:
    tic = time.perf_counter()
    state = jax.block_until_ready(init(jax.random.key(seed)))
    train_s, iteration, curve = time.perf_counter() - tic, 0, []
    while iteration * config.num_envs < max_env_steps:
        tic = time.perf_counter()
        state = jax.block_until_ready(run(state, jnp.int32(iteration)))
        train_s += time.perf_counter() - tic
        iteration += chunk
        success = float(np.mean(np.asarray(play(policy_params(state)))))
        curve.append({"env_steps": iteration * config.num_envs, "train_s": round(train_s, 2), "success": success})
        print(json.dumps({"seed": seed, **curve[-1]}), file=sys.stderr, flush=True)
        if success >= threshold:
            break
    reached = curve[-1]["success"] >= threshold
    out["seeds"].append({"seed": seed, "reached": reached, "curve": curve,
                         "env_steps_to_threshold": curve[-1]["env_steps"] if reached else None,
                         "train_s_to_threshold": curve[-1]["train_s"] if reached else None,
                         "seconds_to_threshold": round(setup_s + curve[-1]["train_s"], 2) if reached else None})
print(json.dumps(out))
"""


COLD = {"JAXPLAN_PROGRAM_CACHE": "off"}


def measure(checkout: str, overrides: dict, seeds: list[int], max_env_steps: int, threshold: float,
            episodes: int, environment: dict | None = None) -> dict:
    """One fresh process's run of `seeds` on `checkout`; `environment` adds variables (the caches), cold by default."""
    env = {key: value for key, value in os.environ.items() if not key.startswith("JAX_COMPILATION_CACHE")}
    env.update({"PYTHONPATH": checkout, "JAX_PLATFORMS": "cpu", **(COLD if environment is None else environment)})
    args = [json.dumps(overrides), ",".join(map(str, seeds)), str(max_env_steps), str(threshold), str(episodes)]
    result = subprocess.run([sys.executable, "-c", CHILD, *args], env=env, cwd=checkout, capture_output=True,
                            text=True, timeout=3600)
    if result.returncode:
        raise SystemExit(f"training {overrides} in {checkout} failed: {result.stderr.strip().splitlines()[-1]}")
    return json.loads(result.stdout.strip().splitlines()[-1])


def summary(runs: list[dict]) -> dict:
    """A setting's medians over every seed of its runs; None where a seed missed the threshold."""
    seeds = [seed for run in runs for seed in run["seeds"]]
    reached = all(seed["reached"] for seed in seeds)
    median = lambda key: statistics.median(seed[key] for seed in seeds) if reached else None  # noqa: E731
    return {"reached": reached, "seconds_to_threshold": median("seconds_to_threshold"),
            "train_s_to_threshold": median("train_s_to_threshold"),
            "env_steps_to_threshold": median("env_steps_to_threshold"),
            "setup_s": statistics.median(run["setup_s"] for run in runs)}


def chosen(screen: list[dict]) -> str:
    """The screen's rule (the module's docstring): the fastest setting whose every seed reached the
    threshold, if it is at least 10% below the preset's; else the preset."""
    by_name = {row["candidate"]: row for row in screen}
    reached = [row for row in screen if row["reached"]]
    if not reached:
        return "preset"
    best = min(reached, key=lambda row: row["seconds_to_threshold"])
    preset = by_name.get("preset")
    if preset is None or not preset["reached"]:
        return best["candidate"]
    return best["candidate"] if best["seconds_to_threshold"] <= 0.9 * preset["seconds_to_threshold"] else "preset"


def write(path: str, record: dict) -> None:
    from jaxplan.training.checkpoint import write_atomic

    write_atomic(path, json.dumps(record, indent=1).encode())


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("mode", choices=("screen", "confirm"))
    parser.add_argument("--baseline", help="confirm: a checkout of the baseline commit (git worktree)")
    parser.add_argument("--candidate", help="confirm: the CANDIDATES entry the screen chose")
    parser.add_argument("--rounds", type=int, default=2, help="confirm: alternating rounds of both checkouts")
    parser.add_argument("--max-env-steps", type=int, default=61_440)
    parser.add_argument("--threshold", type=float, default=0.95)
    parser.add_argument("--episodes", type=int, default=200)
    args = parser.parse_args()
    from jaxplan import provenance
    from studies.learner_speed.pqn_speed_ab import commit_of

    here = os.path.join(ROOT, "studies", "learner_speed")
    common = dict(max_env_steps=args.max_env_steps, threshold=args.threshold, episodes=args.episodes)
    if args.mode == "screen":
        rows = []
        for name, overrides in CANDIDATES.items():
            run = measure(ROOT, overrides, [0, 1, 2], **common)
            rows.append({"candidate": name, "overrides": overrides, **summary([run]), "run": run})
            print(f"{name}: {rows[-1]['seconds_to_threshold']} s to threshold (setup {run['setup_s']:.1f} s; "
                  f"env steps {[s['env_steps_to_threshold'] for s in run['seeds']]})", flush=True)
        record = {"provenance": provenance.provenance(), "command": "python studies/learner_speed/threshold_ab.py "
                  "screen", **common, "seeds": [0, 1, 2], "statistic": "median", "rows": rows,
                  "chosen": chosen(rows)}
        write(os.path.join(here, "threshold_screen.json"), record)
        print(f"chosen: {record['chosen']}")
        return
    if not args.baseline or args.candidate not in CANDIDATES:
        raise SystemExit(f"confirm needs --baseline and --candidate, one of {', '.join(CANDIDATES)}")
    seeds = [3, 4, 5]
    caches = tempfile.mkdtemp(prefix="threshold-ab-")
    # Cold: nothing compiled before. Warm: a second run of the same config, its programs compiled by a first
    # (untimed) one: this checkout through its program cache, the baseline through JAX's persistent cache,
    # the strongest way a user of the baseline has to skip the compile.
    jax_cache = {"JAX_COMPILATION_CACHE_DIR": os.path.join(caches, "jax"),
                 "JAX_PERSISTENT_CACHE_MIN_COMPILE_TIME_SECS": "0", **COLD}
    sides = {"baseline": (args.baseline, {}, COLD), "this": (ROOT, CANDIDATES[args.candidate], COLD),
             "baseline_warm": (args.baseline, {}, jax_cache),
             "this_warm": (ROOT, CANDIDATES[args.candidate], {"JAXPLAN_PROGRAM_CACHE": os.path.join(caches, "ours")})}
    for side in ("baseline_warm", "this_warm"):  # the first runs that fill the caches
        checkout, overrides, environment = sides[side]
        measure(checkout, overrides, seeds[:1], max_env_steps=5_120, threshold=1.1, episodes=1,
                environment=environment)
    runs: dict[str, list] = {side: [] for side in sides}
    for round_ in range(args.rounds):
        for side, (checkout, overrides, environment) in sides.items():
            runs[side].append(measure(checkout, overrides, seeds, **common, environment=environment))
            print(f"round {round_} {side}: {summary(runs[side][-1:])}", flush=True)
    shutil.rmtree(caches, ignore_errors=True)
    results = {side: summary(r) for side, r in runs.items()}

    def speedup(mine: str, theirs: str) -> float | None:
        a, b = results[theirs], results[mine]
        return a["seconds_to_threshold"] / b["seconds_to_threshold"] if a["reached"] and b["reached"] else None

    record = {"provenance": provenance.provenance(), "command": "python studies/learner_speed/threshold_ab.py "
              f"confirm --baseline {args.baseline} --candidate {args.candidate}", **common, "seeds": seeds,
              "rounds": args.rounds, "statistic": "median over every seed of every round",
              "baseline_commit": commit_of(args.baseline), "candidate": args.candidate,
              "overrides": CANDIDATES[args.candidate], **results,
              "speedup": speedup("this", "baseline"), "speedup_warm": speedup("this_warm", "baseline_warm"),
              "runs": runs}
    write(os.path.join(here, "threshold_ab.json"), record)
    print(f"cold: {record['speedup']}x, warm: {record['speedup_warm']}x")

if __name__ == "__main__":
    main()
