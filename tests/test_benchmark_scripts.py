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
