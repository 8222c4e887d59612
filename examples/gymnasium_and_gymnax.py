"""The ball world behind the two common RL interfaces: Gymnasium's, and gymnax 0.x's five-value step.

- `jaxplan.compat.gymnasium.GymnasiumEnv`: a `gymnasium.Env` (NumPy in and out, `reset(seed=...)`) for
  SB3, CleanRL and the like; `register_envs()` also makes `gymnasium.make("jaxplan/crossing-v0")` work.
- `jaxplan.compat.gymnax.LegacyStep`: wraps any jaxplan env so `step` returns gymnax 0.x's
  `(obs, state, reward, done, info)`, which rejax and PureJaxRL expect; still pure and jittable.
  (gymnax 1.x code needs no wrapper: the env's own six-value step is gymnax's.)

Run:  python examples/gymnasium_and_gymnax.py [--quick]
"""

import sys

import gymnasium
import jax

import jaxplan
from jaxplan.compat.gymnasium import GymnasiumEnv, register_envs
from jaxplan.compat.gymnax import LegacyStep


def main(quick: bool = False) -> None:
    steps = 10 if quick else 200
    env, params = jaxplan.make("crossing")

    ids = register_envs()  # then gymnasium.make("jaxplan/crossing-v0") builds the same env as this:
    gym_env = GymnasiumEnv(env, params)
    print(f"registered {len(ids)} Gymnasium ids, {ids[0]} among them: {ids[0] in gymnasium.registry}")
    gym_env.action_space.seed(0)
    obs, _ = gym_env.reset(seed=0)
    total = 0.0
    for _ in range(steps):
        obs, reward, terminated, truncated, info = gym_env.step(gym_env.action_space.sample())
        total += reward
        if terminated or truncated:  # Gymnasium's contract: the caller resets
            obs, _ = gym_env.reset()
    print(f"gymnasium: obs {obs.shape} {obs.dtype}, {gym_env.action_space}; last info {info}")
    print(f"gymnasium reward over {steps} random steps: {total:.2f}")

    legacy = LegacyStep(env)  # every other attribute (action_space, observe, ...) is the wrapped env's
    key, reset_key = jax.random.split(jax.random.key(0))
    obs, state = legacy.reset(reset_key, params)
    step = jax.jit(legacy.step)
    total, episodes = 0.0, 0
    for _ in range(steps):
        key, action_key, step_key = jax.random.split(key, 3)
        action = legacy.action_space(params).sample(action_key)
        obs, state, reward, done, info = step(step_key, state, action, params)  # auto-resets on done
        total, episodes = total + float(reward), episodes + int(done)
    print(f"gymnax-0.x step: {episodes} episode(s) done, terminated/truncated kept in info: "
          f"{sorted(k for k in info if k in ('terminated', 'truncated'))}")
    print(f"legacy-step reward over {steps} random steps: {total:.2f}")


if __name__ == "__main__":
    main(quick="--quick" in sys.argv)
