"""The NumPy baseline of `make bench-env` steps and draws the same world as the JAX one it is timed against."""

import os
import sys

import jax
import jax.numpy as jnp
import numpy as np

import jaxplan

sys.path.insert(0, os.path.join(os.path.dirname(__file__), "..", "benchmarks"))
from numpy_world import NumpyWorld  # noqa: E402

# Where the two differ at all it is a pixel whose centre lies within float32 rounding of a shape's
# edge; the README states this bound.
MAX_PIXEL_MISMATCH = 1e-3


def test_numpy_world_matches_the_jax_world_step_by_step():
    env, params = jaxplan.make("random", num_obstacles=8, max_obstacles=8)
    envs, steps = 32, 12
    states = jax.vmap(env.reset_env, in_axes=(0, None))(jax.random.split(jax.random.key(0), envs), params)
    world = NumpyWorld(states, params)
    actions = np.random.default_rng(0).integers(0, params.num_actions, (steps, envs))
    step = jax.jit(jax.vmap(env.step_env, in_axes=(0, 0, 0, None)))
    observe = jax.jit(jax.vmap(env.observe, in_axes=(0, None)))
    mismatch = []
    np.testing.assert_array_equal(world.render(), observe(states, params))
    live = np.ones(envs, bool)
    for t in range(steps):
        frames, collided = world.step(actions[t])
        states = step(jax.random.split(jax.random.key(t), envs), states, jnp.asarray(actions[t], jnp.int32), params)
        np.testing.assert_allclose(world.robot_pos, states.robot_pos, atol=1e-5)
        np.testing.assert_allclose(world.obstacle_pos, states.obstacle_pos, atol=1e-4)
        # Collision flags agree while an episode lives (JAX keeps stepping after an end; so does NumPy).
        np.testing.assert_array_equal(collided[live], np.asarray(states.collided)[live])
        live &= ~np.asarray(states.collided)
        mismatch.append(np.mean(frames != np.asarray(observe(states, params))))
    assert live.sum() < envs and live.sum() > 0, "some episodes must collide, some live on"
    assert max(mismatch) <= MAX_PIXEL_MISMATCH, mismatch
