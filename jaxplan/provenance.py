"""Where a result came from: the machine, the package versions and the commit, for every results file."""

from __future__ import annotations

import datetime
import importlib.metadata
import os
import platform
import subprocess

REPO = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))  # the checkout, where jaxplan is one
PACKAGES = ("jax", "jaxlib", "flax", "optax", "chex", "numpy", "orbax-checkpoint", "torch")


def _git(repo: str, *args: str) -> str | None:
    try:
        done = subprocess.run(["git", "-C", repo, *args], capture_output=True, text=True, timeout=10)
    except (OSError, subprocess.SubprocessError):
        return None
    return done.stdout.strip() if done.returncode == 0 else None


def _cpu_model() -> str:
    try:
        with open("/proc/cpuinfo") as f:
            for line in f:
                if line.startswith("model name"):
                    return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or platform.machine()


def _version(package: str) -> str | None:
    try:
        return importlib.metadata.version(package)
    except importlib.metadata.PackageNotFoundError:
        return None


CODE = ("*.py", "*.yaml", "pyproject.toml", "Makefile")
"""What counts as code for `dirty`: results and write-ups (JSON, Markdown, pictures) leave the code as committed."""


def commit(repo: str = REPO) -> dict:
    """The checkout's commit and whether tracked code differs from it (None outside a git checkout)."""
    sha = _git(repo, "rev-parse", "HEAD")
    status = _git(repo, "status", "--porcelain", "--untracked-files=no", "--", *CODE)
    return {"commit": sha, "dirty": bool(status) if status is not None else None}


def provenance(repo: str = REPO) -> dict:
    """Date, commit (of the checkout at `repo`), machine and versions, as plain JSON values."""
    import jax  # late: a results file may be written by a process that imported it already

    return {
        "date": datetime.datetime.now(datetime.UTC).isoformat(timespec="seconds"),
        **commit(repo),
        "machine": {"cpu": _cpu_model(), "cores": os.cpu_count(), "platform": platform.platform(),
                    "devices": [str(d) for d in jax.devices()]},
        "versions": {"python": platform.python_version(),
                     **{p: v for p in PACKAGES if (v := _version(p)) is not None}},
    }
