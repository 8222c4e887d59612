"""A trained policy in a plain control loop: observe, pick the greedy action, step the world.

It plays the packaged `pretrained:mixture-clean` policy (no training needed), or the run folder you
give it (`jaxplan train ... --run-dir DIR`), loaded with `jaxplan.deploy.run_policy.load`. The world
is a scenario drawn as that policy was trained to see it (its image fields), and one episode runs one
step at a time, printing where the robot is and what it chose: the loop a robot's code would run.

Run:  python examples/control_loop.py [RUN_DIR] [--scenario NAME] [--quick]
"""

import sys

import jax
import jax.numpy as jnp

import jaxplan
from jaxplan.deploy import pretrained, run_policy
from jaxplan.world.params import SENSOR_FIELDS


def main(run_dir: str | None = None, scenario: str = "circle_crossing", quick: bool = False) -> None:
    policy = run_policy.load(run_dir or pretrained.folder("mixture-clean"))  # config, network and parameters
    sees = {name: value for name, value in policy.config.env_overrides if name in SENSOR_FIELDS}
    env, params = jaxplan.make(scenario, **sees)  # the scenario, drawn as this policy reads it
    act = jax.jit(lambda obs: jnp.argmax(policy.trainer.network.apply(policy.params, obs[None])[0]))
    step = jax.jit(env.step)

    key, reset_key = jax.random.split(jax.random.key(1))
    obs, state = env.reset(reset_key, params)
    print(f"policy of {run_dir or 'pretrained:mixture-clean'} (env step {policy.step}) on {scenario}; "
          f"goal at {state.goal.tolist()}")
    episode_return = 0.0
    for t in range(int(params.max_steps)):
        action = act(obs)
        key, step_key = jax.random.split(key)
        x, y = state.robot_pos.tolist()
        obs, state, reward, terminated, truncated, info = step(step_key, state, action, params)
        episode_return += float(reward)
        if not quick or t % 10 == 0:
            print(f"step {t:3d}  position ({x:5.2f}, {y:5.2f})  action {int(action)}  reward {float(reward):+.3f}")
        if terminated or truncated:  # `step` has already reset the world; the episode's end is in info
            break
    outcome = "goal" if info["success"] else "collision" if info["collision"] else "timeout"
    print(f"episode ended after {t + 1} steps: {outcome}, return {episode_return:.2f}")


if __name__ == "__main__":
    args = sys.argv[1:]
    scenario = args[args.index("--scenario") + 1] if "--scenario" in args else "circle_crossing"
    runs = [a for i, a in enumerate(args) if not a.startswith("--") and (i == 0 or args[i - 1] != "--scenario")]
    main(runs[0] if runs else None, scenario, quick="--quick" in args)
