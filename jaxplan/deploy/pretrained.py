"""Pretrained policies shipped with the package, to try without training: `--policy pretrained:NAME`.

Each is one member of a committed training run, kept as a run folder of its own inside the package
(config.json with num_seeds 1, eval.json, the parameters it plays under params/ or, for a run that keeps
the Polyak average, params_ema/, each <step>.msgpack with its .sha256 digest) and a
provenance.json that names the run, the member, the digest of the file it was cut from and how it
was chosen. Loading goes through `jaxplan.deploy.run_policy.load`, which checks the digest.
"""

from __future__ import annotations

import importlib.resources
import json
import os

PREFIX = "pretrained:"
NAMES = ("mixture-clean", "mixture-noisy")
"""mixture-clean: the suite on true sensing; mixture-noisy: the suite on the robot's own tracks of noisy reports."""


def folder(name: str) -> str:
    """The packaged run folder of pretrained policy `name`; ValueError naming the allowed names otherwise."""
    if name not in NAMES:
        raise ValueError(f"pretrained policy {name!r} is not shipped; the package has {', '.join(NAMES)}")
    path = os.fspath(importlib.resources.files("jaxplan.deploy") / "pretrained" / name)
    if not os.path.isfile(os.path.join(path, "config.json")):
        raise ValueError(f"pretrained policy {name!r} is missing from this install ({path}); reinstall jaxplan")
    return path


def provenance(name: str) -> dict:
    """Where pretrained policy `name` comes from: its run, member, source digest and the rule that chose it."""
    with open(os.path.join(folder(name), "provenance.json")) as f:
        return json.load(f)
