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

from jaxplan.cli import export as export_cli
from jaxplan.deploy import export
from jaxplan.deploy import run_policy as policy
from jaxplan.training import checkpoint
from jaxplan.world.registry import make

pytestmark = pytest.mark.xdist_group("finished_run")

# The loader's stated requirements (jaxplan/deploy/loader.py): jax with what jax itself imports, and flatbuffers for
# jax.export's deserialisation.
LOADER_NEEDS = ("jax", "jaxlib", "numpy", "ml_dtypes", "opt_einsum", "scipy", "flatbuffers")

# Runs in a fresh interpreter without site-packages (-I -S): only the standard library and a folder that links the
# loader's requirements alone (sys.argv[3]) can be imported.
JAX_ONLY = """
import sys
sys.path.insert(0, sys.argv[3])
import json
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


def only_requirements(folder) -> str:
    """A folder of links to the site-packages entries of LOADER_NEEDS alone (packages, metadata, bundled libraries)."""
    site = os.path.dirname(os.path.dirname(np.__file__))
    folder.mkdir()
    for entry in os.listdir(site):
        name = entry.split("-")[0].removesuffix(".libs").removesuffix(".py").lower()
        if name in LOADER_NEEDS:
            os.symlink(os.path.join(site, entry), folder / entry)
    return str(folder)


def _read_json(path):
    with open(path) as f:
        return json.load(f)


def test_exported_programs_give_the_trainers_actions_with_only_jax(finished_run, tmp_path, reset_episodes, capsys):
    out = str(tmp_path / "export")
    assert export_cli.main([finished_run, "--seed-index", "chosen", "--out", out]) == 0
    assert f"exported {finished_run} member 0 of 1 (env step " in capsys.readouterr().out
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
    done = subprocess.run([sys.executable, "-I", "-S", "-c", JAX_ONLY, out, str(tmp_path / "cases.npz"),
                           only_requirements(tmp_path / "site")], capture_output=True, text=True, timeout=300,
                          cwd=str(tmp_path))
    assert done.returncode == 0, done.stderr
    got = json.loads(done.stdout)
    assert got["imported"] == []
    assert got["images"] == got["states"] == expected.tolist()
    np.testing.assert_allclose(got["velocity"], [0.0, 1.0], atol=1e-6)  # action 3: a quarter turn, full speed
    assert _read_json(os.path.join(out, "example_action.json"))["action"] in range(9)


def test_the_refusing_interpreter_refuses_what_the_loader_does_not_need(tmp_path):
    """The fresh interpreter above really is bare: jax imports there, flax and jaxplan do not."""
    script = JAX_ONLY.split("import json")[0] + "import jax\nimport flax\n"
    done = subprocess.run([sys.executable, "-I", "-S", "-c", script, "", "", only_requirements(tmp_path / "site")],
                          capture_output=True, text=True, timeout=120, cwd=str(tmp_path))
    assert done.returncode != 0 and "No module named 'flax'" in done.stderr, done.stderr
    done = subprocess.run([sys.executable, "-I", "-S", "-c", "import jaxplan"], capture_output=True, text=True,
                          timeout=60, cwd=str(tmp_path))
    assert "No module named 'jaxplan'" in done.stderr


def test_export_checks_the_member_and_the_platforms_before_it_compiles(tmp_path, capsys):
    out = str(tmp_path / "export")
    assert export_cli.main(["pretrained:mixture-clean", "--seed-index", "1", "--out", out]) == 2
    assert "seed index must be in [0, 1)" in capsys.readouterr().err
    assert export_cli.main(["pretrained:mixture-clean", "--platforms", "foo", "--out", out]) == 2
    assert "--platforms must be among cpu, cuda, rocm, tpu, got foo" in capsys.readouterr().err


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
    assert export_cli.main([str(tmp_path)]) == 2
    assert "not a run folder" in capsys.readouterr().err


def test_an_older_save_loads_by_its_step_and_a_damaged_one_is_refused_not_replaced(finished_run, tmp_path):
    import shutil

    run_dir = str(tmp_path / "run")
    shutil.copytree(finished_run, run_dir)
    params_dir = os.path.join(run_dir, "params")
    newest, previous = checkpoint.params_steps(params_dir)[-1], checkpoint.params_steps(params_dir)[-2]
    with open(os.path.join(params_dir, f"{newest}.msgpack"), "r+b") as f:
        f.truncate(100)
    older = policy.load(run_dir, at_step=previous)
    assert older.step == previous
    chex.assert_trees_all_equal(older.params, policy.load(finished_run, at_step=previous).params)
    with pytest.raises(ValueError, match=f"env step {newest} is unreadable"):
        policy.load(run_dir, at_step=newest)
    with pytest.raises(ValueError, match=f"{newest}.msgpack does not match its digest"):
        policy.load(run_dir)  # never the older one in its place (tests/test_faults.py: --resume writes it again)
    with pytest.raises(ValueError, match="no params file of env step 7"):
        policy.load(run_dir, at_step=7)
