"""`python -m jaxplan.export`: the exported programs run where only JAX is installed and act as the trainer does."""

import json
import os
import subprocess
import sys

import chex
import jax
import jax.numpy as jnp
import numpy as np
import pytest

from jaxplan import checkpoint, export, policy
from jaxplan.world.registry import make

pytestmark = pytest.mark.xdist_group("finished_run")

# Runs in a fresh interpreter: the loader alone, then a check that nothing of jaxplan's stack came with it.
JAX_ONLY = """
import json, sys
import numpy as np
sys.path.insert(0, sys.argv[1])
import load_policy
policy = load_policy.load(sys.argv[1])
cases = np.load(sys.argv[2])
states = [{k[len("state_"):]: cases[k][i] for k in cases.files if k.startswith("state_")}
          for i in range(len(cases["images"]))]
print(json.dumps({"images": policy.act_on_images(cases["images"]).tolist(),
                  "states": [policy.act_on_state(**s) for s in states],
                  "velocity": policy.velocity(3).tolist(),
                  "imported": sorted(m for m in ("jaxplan", "flax", "optax", "orbax", "chex") if m in sys.modules)}))
"""


def _read_json(path):
    with open(path) as f:
        return json.load(f)


def test_exported_programs_give_the_trainers_actions_with_only_jax(finished_run, tmp_path, reset_episodes):
    out = str(tmp_path / "export")
    assert export.main([finished_run, "--out", out]) == 0
    assert sorted(os.listdir(out)) == ["example_action.json", "example_state.npz", "images.jaxexport",
                                       "load_policy.py", "policy.json", "state.jaxexport"]
    meta = _read_json(os.path.join(out, "policy.json"))
    assert meta["period_s"] == 0.2 and len(meta["action_velocity_m_s"]) == 9
    # The trainer's own network (its CPU implementation, not the export's) on validation states.
    run = policy.load(finished_run)
    env, params = make("crossing")
    states = jax.tree.map(lambda x: x[:6], reset_episodes("crossing"))
    images = np.asarray(jax.jit(jax.vmap(env.observe, in_axes=(0, None)))(states, params))
    expected = np.asarray(jnp.argmax(jax.jit(run.trainer.network.apply)(run.params, images), -1))
    inputs = {f"state_{k}": np.asarray(v) for k, v in export.state_inputs(states).items()}
    np.savez(tmp_path / "cases.npz", images=images, **inputs)
    done = subprocess.run([sys.executable, "-c", JAX_ONLY, out, str(tmp_path / "cases.npz")],
                          capture_output=True, text=True, timeout=300, cwd=str(tmp_path))
    assert done.returncode == 0, done.stderr
    got = json.loads(done.stdout)
    assert got["imported"] == []
    assert got["images"] == got["states"] == expected.tolist()
    np.testing.assert_allclose(got["velocity"], [0.0, 1.0], atol=1e-6)  # action 3: a quarter turn, full speed
    assert _read_json(os.path.join(out, "example_action.json"))["action"] in range(9)


def test_params_files_sit_beside_the_checkpoints_and_load_alone(finished_run):
    params_dir = os.path.join(finished_run, "params")
    steps = checkpoint.params_steps(params_dir)
    assert steps and steps[-1] == checkpoint.latest_step(os.path.join(finished_run, "checkpoints"))
    size = os.path.getsize(os.path.join(params_dir, f"{steps[-1]}.msgpack"))
    ckpt = os.path.join(finished_run, "checkpoints", str(steps[-1]))
    whole = sum(os.path.getsize(os.path.join(d, f)) for d, _, fs in os.walk(ckpt) for f in fs)
    assert size < whole  # no replay, no optimiser state
    raw, meta = checkpoint.load_params(params_dir, steps[-1])
    assert meta["env_steps"] == steps[-1]
    run = policy.load(finished_run)
    for path, leaf in jax.tree_util.tree_flatten_with_path(run.params)[0]:
        node = raw
        for entry in path:
            node = node[checkpoint.path_name((entry,))]
        np.testing.assert_array_equal(node[0], leaf)


def test_export_refuses_what_it_cannot_serve(tmp_path, capsys):
    assert export.main([str(tmp_path)]) == 2
    assert "not a run folder" in capsys.readouterr().err


def test_a_damaged_params_file_falls_back_to_the_previous_one(finished_run, tmp_path):
    import shutil

    run_dir = str(tmp_path / "run")
    shutil.copytree(finished_run, run_dir)
    params_dir = os.path.join(run_dir, "params")
    newest, previous = checkpoint.params_steps(params_dir)[-1], checkpoint.params_steps(params_dir)[-2]
    with open(os.path.join(params_dir, f"{newest}.msgpack"), "r+b") as f:
        f.truncate(100)
    with pytest.warns(UserWarning, match=f"{newest}.msgpack does not match its digest"):
        run = policy.load(run_dir)
    assert run.step == previous
    # Asked for by its step, an older save loads as itself; the damaged one is refused, not replaced.
    older = policy.load(run_dir, at_step=previous)
    assert older.step == previous
    chex.assert_trees_all_equal(older.params, run.params)
    with pytest.raises(ValueError, match=f"env step {newest} is unreadable"):
        policy.load(run_dir, at_step=newest)
    with pytest.raises(ValueError, match="no params file of env step 7"):
        policy.load(run_dir, at_step=7)
