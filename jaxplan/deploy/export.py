"""A trained policy as serialized JAX programs for a robot (`jaxplan export RUN_DIR --out DIR`).

Writes into DIR:
- `images.jaxexport`: sensor images (B, H, W, C) uint8 -> greedy actions (B,) int32, any batch size.
- `state.jaxexport`: one world state as named arrays -> the greedy action, the sensor (the
  egocentric rasteriser) inside, so a robot supplies positions rather than images.
- `policy.json`: the inputs' shapes and dtypes, the control period and each action's velocity
  command, the run and step it came from.
- `load_policy.py`: the loader (`jaxplan/deploy/loader.py`), which needs `jax` and `flatbuffers` only.
- `example_state.npz`: a validation episode's first state with the action the trainer's network takes,
  for a smoke test on the robot's computer.

The programs are `jax.export` StableHLO with the parameters inside, lowered for the platforms
asked (`--platforms`, CPU by default).
"""

from __future__ import annotations

import json
import os
import shutil

import jax
import jax.numpy as jnp
import numpy as np

from jaxplan import provenance
from jaxplan.deploy import run_policy
from jaxplan.evaluation import splits
from jaxplan.training import checkpoint
from jaxplan.world import dynamics
from jaxplan.world.environment import Environment
from jaxplan.world.state import EnvState, exact_sensing

STATE_INPUTS = ("robot_pos", "robot_vel", "goal", "path", "obstacle_pos", "obstacle_vel", "obstacle_radius",
                "obstacle_active", "obstacle_prev_pos")
"""The EnvState fields a robot supplies; time and the episode's flags do not reach the sensor."""


def state_inputs(state: EnvState) -> dict[str, jax.Array]:
    """The named arrays `state.jaxexport` takes, from an EnvState."""
    return {name: getattr(state, name) for name in STATE_INPUTS}


def _state_from(inputs: dict[str, jax.Array], env_params) -> EnvState:
    # The robot supplies what it perceives, so the image is drawn from the inputs as they are.
    return EnvState(**inputs, time=jnp.int32(0), collided=jnp.bool_(False), reached_goal=jnp.bool_(False),
                    component=jnp.int32(0), sensing=exact_sensing(env_params, inputs["obstacle_pos"]))


def export(run_dir: str, out: str, seed_index: int = 0, platforms: tuple[str, ...] = ("cpu",)) -> dict:
    """Write the folder described in the module's docstring; returns policy.json's content."""
    run = run_policy.load(run_dir, seed_index, conv_impl="xla", compute_dtype="float32")  # portable lowering
    env, env_params, network, params = run.trainer.env, run.trainer.env_params, run.trainer.network, run.params
    if not isinstance(env, Environment):
        raise ValueError(f"{run_dir} was trained on {run.config.env}: export serves ball-world policies only")
    space = env.observation_space(env_params)

    def act_on_images(images):
        return jnp.argmax(network.apply(params, images), -1).astype(jnp.int32)

    def act_on_state(inputs):
        image = env.observe(_state_from(inputs, env_params), env_params)
        return act_on_images(image[None])[0]

    batch = jax.export.symbolic_shape(f"b, {', '.join(map(str, space.shape))}")
    example = jax.tree.map(np.asarray, jax.jit(env.reset_env)(splits.scenario_key("validation", run.config.env),
                                                               env_params))
    example_inputs = state_inputs(example)
    specs = {k: jax.ShapeDtypeStruct(np.shape(v), np.asarray(v).dtype) for k, v in example_inputs.items()}
    programs = {
        "images": jax.export.export(jax.jit(act_on_images), platforms=platforms)(
            jax.ShapeDtypeStruct(batch, space.dtype)),
        "state": jax.export.export(jax.jit(act_on_state), platforms=platforms)(specs),
    }
    os.makedirs(out, exist_ok=True)
    files = {}
    for name, exported in programs.items():
        files[name] = f"{name}.jaxexport"
        checkpoint.write_atomic(os.path.join(out, files[name]), exported.serialize())
    velocities = dynamics.action_directions(env_params) * float(env_params.robot_speed)
    meta = {
        "programs": files, "platforms": list(platforms),
        "image_input": [list(space.shape), np.dtype(space.dtype).name],
        "state_inputs": {k: [list(s.shape), np.dtype(s.dtype).name] for k, s in specs.items()},
        "period_s": float(env_params.dt), "action_velocity_m_s": velocities.round(6).tolist(),
        "robot_radius_m": float(env_params.robot_radius), "arena_m": [float(env_params.arena_width),
                                                                     float(env_params.arena_height)],
        "source": {"run_dir": run_dir, "env": run.config.env, "env_steps": run.step, "seed_index": seed_index,
                   "members": run.members,
                   "provenance": provenance.provenance()},
    }
    with open(os.path.join(out, "policy.json"), "w") as f:
        json.dump(meta, f, indent=2)
    example_action = int(jax.jit(act_on_state)(example_inputs))  # eager, the rasteriser is thousands of ops
    np.savez(os.path.join(out, "example_state.npz"), **example_inputs)
    with open(os.path.join(out, "example_action.json"), "w") as f:
        json.dump({"action": example_action}, f)
    shutil.copyfile(os.path.join(os.path.dirname(__file__), "loader.py"), os.path.join(out, "load_policy.py"))
    return meta
