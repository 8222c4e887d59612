"""A custom environment from the functional API: your own scenario, registered and made by name.

A scenario is a plain function `(key, params) -> EnvState` (see jaxplan/world/scenarios.py); this one
sends two balls across the robot's straight path from either side. `jaxplan.register` files it under a
name with the EnvParams fields it changes, `jaxplan.make` builds (env, params), and the env's pure
`reset` / `step` are jitted and vmapped over 8 worlds stepped with random actions.

Run:  python examples/custom_environment.py [--quick]
"""

import sys

import jax
import jax.numpy as jnp

import jaxplan


def two_crossing_balls(key: jax.Array, params: jaxplan.EnvParams) -> jaxplan.EnvState:
    """Start bottom-left, goal top-right; one ball from each side crosses the path's middle."""
    key_speed, key_radius = jax.random.split(key)
    start, goal = jnp.asarray(params.start, jnp.float32), jnp.asarray(params.goal, jnp.float32)
    unit = (goal - start) / jnp.linalg.norm(goal - start)
    normal = jnp.stack([-unit[1], unit[0]])
    middle = (start + goal) / 2
    pos = jnp.stack([middle + 3.0 * normal, middle - 3.0 * normal])
    speed = jax.random.uniform(key_speed, (2, 1), minval=params.obstacle_speed_min, maxval=params.obstacle_speed_max)
    radius = jax.random.uniform(key_radius, (2,), minval=params.obstacle_radius_min, maxval=params.obstacle_radius_max)
    pad = params.max_obstacles - 2  # every state has max_obstacles slots; the unused ones are inactive
    return jaxplan.new_state(params, start, goal, jnp.pad(pos, ((0, pad), (0, 0))),
                             jnp.pad(speed * jnp.stack([-normal, normal]), ((0, pad), (0, 0))),
                             jnp.pad(radius, (0, pad), constant_values=params.obstacle_radius_min),
                             jnp.arange(params.max_obstacles) < 2)


def main(quick: bool = False) -> None:
    jaxplan.register("two_crossing", two_crossing_balls, max_obstacles=2, num_obstacles=2)
    env, params = jaxplan.make("two_crossing", obstacle_speed_max=0.8)  # any EnvParams field can be overridden
    num_envs, steps = 8, 20 if quick else 200
    reset = jax.jit(jax.vmap(env.reset, in_axes=(0, None)))
    step = jax.jit(env.step_batch)  # vmap(env.step)'s values; resets finished episodes itself
    key, reset_key = jax.random.split(jax.random.key(0))
    obs, state = reset(jax.random.split(reset_key, num_envs), params)
    total, ended = jnp.zeros(num_envs), 0
    for _ in range(steps):
        key, action_key, step_key = jax.random.split(key, 3)
        actions = jax.random.randint(action_key, (num_envs,), 0, params.num_actions)
        obs, state, reward, terminated, truncated, info = step(jax.random.split(step_key, num_envs), state,
                                                               actions, params)
        total, ended = total + reward, ended + int(jnp.sum(terminated | truncated))
    print(f"observations {obs.shape} {obs.dtype}; {ended} episodes ended in {steps} steps of {num_envs} envs")
    print(f"reward sum over {num_envs} envs x {steps} steps: {float(total.sum()):.2f}")


if __name__ == "__main__":
    main(quick="--quick" in sys.argv)
