"""The world's batched env steps per second on this checkout and on a baseline checkout, in one run, and
whether the two draw the same frames (issue 33's bar for the sensor: 2x at 64 and 1,024 envs, frames unchanged).

    git worktree add /tmp/base 4bb3db5
    python studies/learner_speed/env_speed_ab.py --baseline /tmp/base

Each measurement is a fresh process importing jaxplan from one checkout (PYTHONPATH). It times what
`make bench-env` times (a scan of batched random-action steps of the `random` scenario, observations in
the carry, the median of `--repeats` runs after a warm-up) through the batched step that checkout offers
(`env.step_batch`, or `vmap(env.step)` where there is none), and hashes the frames of a fixed rollout with
many episode ends (every scenario below, 64 envs, 60 steps, episodes cut at 12 steps). Checkouts alternate
`--rounds` times. Writes studies/learner_speed/env_speed.json.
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

CHILD = """
import hashlib, json, sys, time
import jax, jax.numpy as jnp
import jaxplan
sizes, obstacles = [int(v) for v in sys.argv[1].split(",")], [int(v) for v in sys.argv[2].split(",")]
repeats = int(sys.argv[3])

def batched(env):
    return getattr(env, "step_batch", None) or jax.vmap(env.step, in_axes=(0, 0, 0, None))

def scan_steps(env, params, n, steps, key):
    step = batched(env)
    def body(carry, key):
        states, _ = carry
        key_act, key_step = jax.random.split(key)
        actions = jax.random.randint(key_act, (n,), 0, params.num_actions)
        obs, states, *_ = step(jax.random.split(key_step, n), states, actions, params)
        return (states, obs), obs
    return body

rates = {}
for count in obstacles:
    env, params = jaxplan.make("random", num_obstacles=count, max_obstacles=count)
    for n in sizes:
        steps = max(4, min(400, 40960 // n))
        obs, states = jax.vmap(env.reset, in_axes=(0, None))(jax.random.split(jax.random.key(0), n), params)
        body = scan_steps(env, params, n, steps, None)
        run = jax.jit(lambda key, states, obs: jax.lax.scan(lambda c, k: (body(c, k)[0], None), (states, obs),
                                                            jax.random.split(key, steps))[0])
        compiled = run.lower(jax.random.key(1), states, obs).compile()
        jax.block_until_ready(compiled(jax.random.key(1), states, obs))
        seconds = []
        for _ in range(repeats):
            start = time.perf_counter()
            jax.block_until_ready(compiled(jax.random.key(2), states, obs))
            seconds.append(time.perf_counter() - start)
        rates[f"{count}x{n}"] = n * steps / sorted(seconds)[len(seconds) // 2]
frames = {}
for name in ("random", "crossing", "circle_crossing"):
    env, params = jaxplan.make(name)
    params = params.replace(max_steps=12)
    obs, states = jax.vmap(env.reset, in_axes=(0, None))(jax.random.split(jax.random.key(0), 64), params)
    body = scan_steps(env, params, 64, 60, None)
    seen = jax.jit(lambda s, o: jax.lax.scan(body, (s, o), jax.random.split(jax.random.key(1), 60))[1])(states, obs)
    frames[name] = hashlib.sha256(jax.device_get(seen).tobytes()).hexdigest()
print(json.dumps({"steps_per_s": rates, "frames_sha256": frames}))
"""


def measure(checkout: str, sizes: str, obstacles: str, repeats: int) -> dict:
    env = {**os.environ, "PYTHONPATH": checkout, "JAX_PLATFORMS": "cpu"}
    result = subprocess.run([sys.executable, "-c", CHILD, sizes, obstacles, str(repeats)], env=env, cwd=checkout,
                            capture_output=True, text=True, timeout=1800)
    if result.returncode:
        raise SystemExit(f"measuring {checkout} failed: {result.stderr.strip().splitlines()[-1]}")
    return json.loads(result.stdout.strip().splitlines()[-1])


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--baseline", required=True, help="a checkout of the baseline commit (git worktree)")
    parser.add_argument("--envs", default="64,1024")
    parser.add_argument("--obstacles", default="1,8")
    parser.add_argument("--rounds", type=int, default=3)
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--out", default=os.path.join(ROOT, "studies", "learner_speed", "env_speed.json"))
    args = parser.parse_args()
    from jaxplan import provenance
    from studies.learner_speed.pqn_speed_ab import commit_of

    samples = {"baseline": [], "this": []}
    for _ in range(args.rounds):
        for side, checkout in (("baseline", args.baseline), ("this", ROOT)):
            samples[side].append(measure(checkout, args.envs, args.obstacles, args.repeats))
    rows = []
    for cell in samples["this"][0]["steps_per_s"]:
        rates = {side: statistics.median(s["steps_per_s"][cell] for s in runs) for side, runs in samples.items()}
        obstacles, envs = (int(v) for v in cell.split("x"))
        rows.append({"obstacles": obstacles, "num_envs": envs, "baseline_steps_per_s": rates["baseline"],
                     "steps_per_s": rates["this"], "ratio": rates["this"] / rates["baseline"]})
        print(f"obstacles {obstacles} envs {envs}: baseline {rates['baseline']:.0f}, this {rates['this']:.0f} "
              f"steps/s, {rates['this'] / rates['baseline']:.2f}x", flush=True)
    hashes = {side: [s["frames_sha256"] for s in runs] for side, runs in samples.items()}
    same = all(h == hashes["baseline"][0] for runs in hashes.values() for h in runs)
    print(f"frames equal to the baseline's on {', '.join(hashes['this'][0])}: {same}")
    record = {"provenance": provenance.provenance(), "command": "python studies/learner_speed/env_speed_ab.py "
              f"--baseline {args.baseline}", "baseline_commit": commit_of(args.baseline), "rounds": args.rounds,
              "repeats": args.repeats, "statistic": "median", "rows": rows, "frames_equal": same,
              "frames_sha256": hashes, "samples": samples}
    with open(args.out, "w") as f:
        json.dump(record, f, indent=1)


if __name__ == "__main__":
    main()
