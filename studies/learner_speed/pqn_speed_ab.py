"""PQN's env steps per second on this checkout and on a baseline checkout, in one run (issue 33's bar).

    git worktree add /tmp/base 4bb3db5
    python studies/learner_speed/pqn_speed_ab.py --baseline /tmp/base

Each measurement is a fresh process that imports jaxplan from one checkout (PYTHONPATH), builds
the preset's trainer, compiles one chunk of whole rollouts, runs it once to warm up and then
`--repeats` times, and prints the median env steps/s of the whole learner (acting, env,
targets, gradient steps). Checkouts alternate (baseline, this one, baseline, ...) `--rounds`
times so that a host that changes speed during the run moves both alike; the record keeps every
round. Writes studies/learner_speed/pqn_speed.json.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
sys.path.insert(0, ROOT)

# Run in the child: the import paths of both layouts (4bb3db5 kept TrainConfig and PRESETS in jaxplan.config).
CHILD = """
import json, sys, time
import jax, jax.numpy as jnp
from jaxplan.agents import make_train
try:
    from jaxplan.agents.config import TrainConfig
    from jaxplan.agents.presets import PRESETS
except ImportError:
    from jaxplan.config import PRESETS, TrainConfig
preset, rollouts, repeats = sys.argv[1], int(sys.argv[2]), int(sys.argv[3])
config = TrainConfig(**{**PRESETS[preset], "eval_episodes": 0})
trainer = make_train(config)
chunk = config.rollout_steps * rollouts
state = trainer.init(jax.random.key(0))
run = jax.jit(lambda s, first: trainer.run(s, first, chunk)[0])
start = time.perf_counter()
compiled = run.lower(state, jnp.int32(0)).compile()
compile_s = time.perf_counter() - start
state = jax.block_until_ready(compiled(state, jnp.int32(0)))
seconds = []
for i in range(repeats):
    start = time.perf_counter()
    state = jax.block_until_ready(compiled(state, jnp.int32(chunk * (i + 1))))
    seconds.append(time.perf_counter() - start)
print(json.dumps({"env_steps_per_s": chunk * config.num_envs / sorted(seconds)[len(seconds) // 2],
                  "compile_s": compile_s, "seconds": seconds}))
"""


def measure(checkout: str, preset: str, rollouts: int, repeats: int) -> dict:
    env = {**os.environ, "PYTHONPATH": checkout, "JAX_PLATFORMS": "cpu"}
    result = subprocess.run([sys.executable, "-c", CHILD, preset, str(rollouts), str(repeats)], env=env,
                            cwd=checkout, capture_output=True, text=True, timeout=1800)
    if result.returncode:
        raise SystemExit(f"measuring {preset} in {checkout} failed: {result.stderr.strip().splitlines()[-1]}")
    return json.loads(result.stdout.strip().splitlines()[-1])


def commit_of(checkout: str) -> str:
    return subprocess.run(["git", "-C", checkout, "rev-parse", "HEAD"], capture_output=True, text=True,
                          check=True).stdout.strip()


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--baseline", required=True, help="a checkout of the baseline commit (git worktree)")
    parser.add_argument("--presets", default="pqn,mixture-pqn")
    parser.add_argument("--rounds", type=int, default=2)
    parser.add_argument("--rollouts", type=int, default=16, help="rollouts per timed chunk")
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--out", default=os.path.join(ROOT, "studies", "learner_speed", "pqn_speed.json"))
    args = parser.parse_args()
    from jaxplan import provenance

    rows = []
    for preset in args.presets.split(","):
        samples = {"baseline": [], "this": []}
        for _ in range(args.rounds):
            for side, checkout in (("baseline", args.baseline), ("this", ROOT)):
                samples[side].append(measure(checkout, preset, args.rollouts, args.repeats))
        rates = {side: statistics.median(s["env_steps_per_s"] for s in runs) for side, runs in samples.items()}
        rows.append({"preset": preset, "baseline_env_steps_per_s": rates["baseline"],
                     "env_steps_per_s": rates["this"], "ratio": rates["this"] / rates["baseline"],
                     "rounds": samples})
        print(f"{preset}: baseline {rates['baseline']:.0f}, this {rates['this']:.0f} env steps/s, "
              f"{rates['this'] / rates['baseline']:.2f}x", flush=True)
    record = {"provenance": provenance.provenance(), "command": "python studies/learner_speed/pqn_speed_ab.py "
              f"--baseline {args.baseline}", "baseline_commit": commit_of(args.baseline), "rounds": args.rounds,
              "rollouts_per_chunk": args.rollouts, "repeats": args.repeats, "statistic": "median", "rows": rows}
    with open(args.out, "w") as f:
        json.dump(record, f, indent=1)


if __name__ == "__main__":
    main()
