"""A trained policy in a plain control loop: observe, pick the greedy action, step the world.

Give it a run folder (`python -m jaxplan.train ... --run-dir DIR`) and it loads that run's policy
with `jaxplan.deploy.run_policy.load`; without one it first trains a policy into a temporary folder
through the CLI's own entry point (the pqn preset; --quick: a toy network for a few hundred steps,
which collides or wanders, but the loop is the same). Then one episode, one step at a time, printing
where the robot is and what it chose.

Run:  python examples/control_loop.py [RUN_DIR] [--quick]
"""

import os
import sys
import tempfile

import jax
import jax.numpy as jnp

from jaxplan.cli import train as train_cli
from jaxplan.deploy import run_policy

QUICK = ["--num-envs", "8", "--rollout-steps", "4", "--num-minibatches", "4", "--total-env-steps", "128",
         "--log-every", "64", "--checkpoint-every", "128", "--conv-features", "4,4,4", "--hidden", "16"]


def main(run_dir: str | None = None, quick: bool = False) -> None:
    with tempfile.TemporaryDirectory(prefix="jaxplan-example-") as scratch:
        if run_dir is None:
            run_dir = os.path.join(scratch, "run")
            flags = ["--preset", "pqn", "--env", "crossing", "--eval-episodes", "0", "--run-dir", run_dir]
            if train_cli.main(flags + (QUICK if quick else [])) != 0:
                raise SystemExit("training failed")
        policy = run_policy.load(run_dir)  # config, network and parameters, all in memory now
    env, params, network = policy.trainer.env, policy.trainer.env_params, policy.trainer.network
    act = jax.jit(lambda obs: jnp.argmax(network.apply(policy.params, obs[None])[0]))
    step = jax.jit(env.step)

    key, reset_key = jax.random.split(jax.random.key(1))
    obs, state = env.reset(reset_key, params)
    print(f"policy of {run_dir} (env step {policy.step}); goal at {state.goal.tolist()}")
    episode_return = 0.0
    for t in range(params.max_steps):
        action = act(obs)
        key, step_key = jax.random.split(key)
        x, y = state.robot_pos.tolist()
        obs, state, reward, terminated, truncated, info = step(step_key, state, action, params)
        episode_return += float(reward)
        print(f"step {t:3d}  position ({x:5.2f}, {y:5.2f})  action {int(action)}  reward {float(reward):+.3f}")
        if terminated or truncated:  # `step` has already reset the world; the episode's end is in info
            break
    outcome = "goal" if info["success"] else "collision" if info["collision"] else "timeout"
    print(f"episode ended after {t + 1} steps: {outcome}, return {episode_return:.2f}")


if __name__ == "__main__":
    args = [arg for arg in sys.argv[1:] if arg != "--quick"]
    main(args[0] if args else None, quick="--quick" in sys.argv)
