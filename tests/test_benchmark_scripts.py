"""Every benchmark imports as `make bench-*` runs it: a script, its own folder first on the path, from the root.

A benchmark that imports what only the repository root provides (`studies.report`, which renders its table)
used to fail after minutes of timing, at its last line. One process imports each script's module top (its
`main` does not run) with the path a script gets."""

import pathlib
import subprocess
import sys

ROOT = pathlib.Path(__file__).resolve().parents[1]
CHILD = """
import importlib.util, pathlib, sys
folder = pathlib.Path(sys.argv[1]).resolve()
sys.path[:] = [str(folder)] + [p for p in sys.path if p not in ("", str(folder.parent))]
OPTIONAL = ("torch",)
failed = []
for path in sorted(folder.glob("*.py")):
    spec = importlib.util.spec_from_file_location("bench_" + path.stem, path)
    try:
        spec.loader.exec_module(importlib.util.module_from_spec(spec))
        if path.stem not in ("flops", "timing", "numpy_world"):
            import studies.report  # what write_record renders with, at the end of every run
    except ModuleNotFoundError as error:
        if error.name not in OPTIONAL:  # PyTorch, for the peer rows, is installed by the targets that use it
            failed.append(f"{path.name}: {type(error).__name__}: {error}")
    except Exception as error:
        failed.append(f"{path.name}: {type(error).__name__}: {error}")
    sys.modules.pop("studies.report", None), sys.modules.pop("studies", None)
print("\\n".join(failed) or "ok")
"""


def test_every_benchmark_imports_as_a_script():
    result = subprocess.run([sys.executable, "-c", CHILD, str(ROOT / "benchmarks")], cwd=ROOT / "benchmarks",
                            capture_output=True, text=True, timeout=300)
    assert result.returncode == 0, result.stderr[-2000:]
    assert result.stdout.strip() == "ok", result.stdout


def test_every_seed_is_charged_its_setup_and_a_row_is_reached_only_when_every_seed_is():
    import importlib.util
    import os

    folder = str(ROOT / "benchmarks")
    spec = importlib.util.spec_from_file_location("bench_time_to_threshold", os.path.join(folder,
                                                                                         "time_to_threshold.py"))
    saved_path, saved_cache = list(sys.path), os.environ.get("JAXPLAN_PROGRAM_CACHE")
    sys.path.insert(0, folder)
    try:
        module = importlib.util.module_from_spec(spec)
        spec.loader.exec_module(module)
    finally:  # the script puts its folder on the path and turns the program cache off: both undone
        sys.path[:] = saved_path
        if saved_cache is None:
            os.environ.pop("JAXPLAN_PROGRAM_CACHE", None)
        else:
            os.environ["JAXPLAN_PROGRAM_CACHE"] = saved_cache
    seed = lambda setup, bare, reached=True: {  # noqa: E731
        "reached": reached, "setup_s": setup, "seconds_to_threshold": setup + bare if reached else None,
        "seconds_to_threshold_no_compile": bare if reached else None,
        "env_steps_to_threshold": 1000 if reached else None, "success_at_threshold": 0.96 if reached else None}
    # Later seeds found the adapter compiled (1 s of setup, not 6): each is charged the first, cold one.
    charged = module.cold_setup([seed(6.0, 30.0), seed(1.0, 40.0), seed(1.0, 50.0)])
    assert [s["seconds_to_threshold"] for s in charged] == [36.0, 46.0, 56.0]
    assert [s["setup_s_measured"] for s in charged] == [6.0, 1.0, 1.0]
    row = module.summary(charged)
    assert row["reached"] and row["seconds_to_threshold"] == 46.0 and row["seconds_to_threshold_no_compile"] == 40.0
    missed = module.summary(module.cold_setup([seed(6.0, 30.0), seed(1.0, 40.0, reached=False)]))
    assert not missed["reached"] and missed["seconds_to_threshold"] is None


def test_the_pytorch_pqn_computes_the_targets_the_jax_pqn_does():
    torch = __import__("pytest").importorskip("torch")
    import importlib.util

    import jax
    import numpy as np

    from jaxplan.agents import losses

    spec = importlib.util.spec_from_file_location("bench_torch_learners", ROOT / "benchmarks" / "torch_learners.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    rng = np.random.default_rng(0)
    steps, envs = 16, 5
    r, v = rng.normal(size=(steps, envs)).astype(np.float32), rng.normal(size=(steps, envs)).astype(np.float32)
    terminated, truncated = rng.random((steps, envs)) < 0.1, rng.random((steps, envs)) < 0.1
    discount = (0.97 * (1 - terminated)).astype(np.float32)
    lam = (0.65 * (1 - truncated)).astype(np.float32)
    mine = module.lambda_returns(*(torch.from_numpy(x) for x in (r, discount, v, lam))).numpy()
    theirs = jax.vmap(losses.lambda_returns, in_axes=1, out_axes=1)(r, discount, v, lam)
    np.testing.assert_allclose(mine, np.asarray(theirs), rtol=1e-5, atol=1e-5)
