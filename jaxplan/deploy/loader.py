"""Load and run a policy written by `jaxplan export`, with JAX alone: no jaxplan, flax, optax or orbax.

`jaxplan export RUN_DIR --out DIR` copies this file to `DIR/load_policy.py`; a robot's code imports
it from there (or copies it again). It needs `jax` (with jaxlib and what they import: numpy,
ml_dtypes, opt_einsum, scipy) and `flatbuffers`, which jax.export's deserialisation imports and jax
does not install: `pip install jax flatbuffers` (tests/test_export.py runs it where nothing else
can be imported).

    policy = load_policy.load("DIR")
    action = policy.act_on_state(robot_pos=..., goal=..., ...)   # one decision, sensor inside
    velocity = policy.velocity(action)                            # m/s, to send to the base
    actions = policy.act_on_images(images)                        # (B, 80, 80, 3) uint8 -> (B,)

Run as a script (`python load_policy.py DIR`) it makes one decision on the example state saved
with the export and prints it.
"""

from __future__ import annotations

import json
import os
import sys

import jax
import numpy as np


class Policy:
    """The two exported programs and the metadata describing their inputs and actions."""

    def __init__(self, folder: str):
        with open(os.path.join(folder, "policy.json")) as f:
            self.meta = json.load(f)
        self._programs = {}
        for name in ("images", "state"):
            with open(os.path.join(folder, self.meta["programs"][name]), "rb") as f:
                self._programs[name] = jax.export.deserialize(bytearray(f.read()))
        self.period_s = self.meta["period_s"]
        self._velocities = np.asarray(self.meta["action_velocity_m_s"], np.float32)

    def act_on_images(self, images) -> np.ndarray:
        """Greedy actions (B,) int32 for a batch of sensor images (B, H, W, C) uint8."""
        return np.asarray(self._programs["images"].call(np.asarray(images, np.uint8)))

    def act_on_state(self, **state) -> int:
        """The greedy action for one world state given as the named arrays of `meta["state_inputs"]`
        (metres, metres per second, in the arena's frame); the image is drawn inside."""
        spec = self.meta["state_inputs"]
        missing = sorted(set(spec) - set(state))
        unknown = sorted(set(state) - set(spec))
        if missing or unknown:
            raise ValueError(f"state inputs: missing {missing}, unknown {unknown}; expected {sorted(spec)}")
        inputs = {}
        for name, (shape, dtype) in spec.items():
            value = np.asarray(state[name], dtype)
            if value.shape != tuple(shape):
                raise ValueError(f"state input {name} must have shape {tuple(shape)}, got {value.shape}")
            inputs[name] = value
        return int(self._programs["state"].call(inputs))

    def velocity(self, action: int) -> np.ndarray:
        """The robot's velocity command (2,) in m/s for an action, to hold for `period_s` seconds."""
        return self._velocities[action]


def load(folder: str) -> Policy:
    return Policy(folder)


if __name__ == "__main__":
    folder = sys.argv[1] if len(sys.argv) > 1 else os.path.dirname(os.path.abspath(__file__))
    policy = load(folder)
    example = dict(np.load(os.path.join(folder, "example_state.npz")))
    action = policy.act_on_state(**example)
    print(json.dumps({"action": action, "velocity_m_s": policy.velocity(action).tolist()}))
