"""`python -m studies.pretrained`: cut the package's pretrained policies from their committed runs.

Each policy of `jaxplan.deploy.pretrained.NAMES` is one member of a run kept in the repository, the member its
own end-of-run validation check ranks first (`jaxplan.evaluation.selection.chosen_seed`: the choice never reads
the test split). Its folder inside the package is a run folder of one member: config.json (num_seeds 1, no
run_dir, no init_params), eval.json (that member's validation check), the parameters the run plays
(params_ema/<step>.msgpack for a run that keeps the Polyak average, params/ otherwise) with their .sha256,
and provenance.json (the run, the member, the source file's digest, the rule). `--check` rewrites nothing and
exits 1 when a packaged policy differs from what its run gives.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import os
import shutil
import sys
import tempfile

import jax
import numpy as np

from jaxplan import provenance
from jaxplan.agents.config import read_config
from jaxplan.cli.common import OneLineParser
from jaxplan.deploy import pretrained
from jaxplan.evaluation.selection import chosen_seed
from jaxplan.training import checkpoint, run_folder

SOURCES = {"mixture-clean": "studies/recipe/check-long",
           "mixture-noisy": "studies/recipe/check-noisy-long"}
"""The run each pretrained policy is cut from: the two kept checks of the recipe study's last recipe (issue 35),
the policies of the sealed final look: on the true state, and on the robot's own tracks under randomised noise."""
PACKAGE_DIR = os.path.join(provenance.REPO, "jaxplan", "deploy", "pretrained")


def cut(name: str, out_root: str) -> dict:
    """Write pretrained policy `name`'s folder under `out_root` from its source run; returns its provenance."""
    source = os.path.join(provenance.REPO, SOURCES[name])
    config = read_config(source)
    with open(os.path.join(source, "eval.json")) as f:
        evaluation = json.load(f)
    member = chosen_seed(evaluation)
    average = config.params_ema > 0  # what the run plays (run_policy.load): its Polyak average, or its last iterate
    params_dir = run_folder.params_dir(source, average)
    (step,) = checkpoint.params_steps(params_dir)[-1:]
    raw, meta = checkpoint.load_params(params_dir, step)
    one = jax.tree.map(lambda x: np.asarray(x)[member:member + 1], raw)
    folder = os.path.join(out_root, name)
    shutil.rmtree(folder, ignore_errors=True)  # a policy cut from another run leaves no file of its own behind
    os.makedirs(folder)
    alone = dataclasses.replace(config, num_seeds=1, run_dir="", init_params="")
    with open(os.path.join(folder, "config.json"), "w") as f:
        json.dump(dataclasses.asdict(alone), f, indent=2)
    with open(os.path.join(folder, "eval.json"), "w") as f:
        json.dump({"split": evaluation["split"], "seed": evaluation["seed"], "seed_0": evaluation[f"seed_{member}"]},
                  f, indent=2)
    checkpoint.save_params(run_folder.params_dir(folder, average), step, one,
                           {"env_steps": step, "wall_s": meta.get("wall_s"), "num_seeds": 1}, keep=0)
    with open(os.path.join(params_dir, f"{step}.msgpack"), "rb") as f:
        digest = hashlib.sha256(f.read()).hexdigest()
    record = {"name": name, "run": SOURCES[name], "member": member, "env_steps": step, "average": average,
              "source_params": f"{os.path.basename(params_dir)}/{step}.msgpack", "source_sha256": digest,
              "rule": "the member with the highest mean success over the suite in the run's own validation check "
                      "(eval.json), ties to the smaller mean deviation",
              "validation_mean_success": round(float(np.mean([r["success_rate"] for r in
                                                              evaluation[f"seed_{member}"].values()])), 4),
              "trained_on": config.env, "sensing": dict(config.env_overrides).get("sensing_randomise", 0.0) > 0}
    with open(os.path.join(folder, "provenance.json"), "w") as f:
        json.dump(record, f, indent=2)
    return record


def same_folder(a: str, b: str) -> list[str]:
    """The files that differ between two pretrained folders (params compared by value, the rest by text)."""
    differ = []
    for name in ("config.json", "eval.json", "provenance.json"):
        with open(os.path.join(a, name)) as f, open(os.path.join(b, name)) as g:
            if json.load(f) != json.load(g):
                differ.append(name)
    for kind in (checkpoint.PARAMS_FOLDER, checkpoint.AVERAGE_FOLDER):
        steps = checkpoint.params_steps(os.path.join(a, kind))
        if steps != checkpoint.params_steps(os.path.join(b, kind)):
            differ.append(kind)
        elif steps:
            x, _ = checkpoint.load_params(os.path.join(a, kind), steps[-1])
            y, _ = checkpoint.load_params(os.path.join(b, kind), steps[-1])
            if not all(np.array_equal(u, v) for u, v in zip(jax.tree.leaves(x), jax.tree.leaves(y))):
                differ.append(kind)
    return differ


def main(argv: list[str] | None = None) -> int:
    parser = OneLineParser(prog="python -m studies.pretrained", description=__doc__.splitlines()[0])
    parser.add_argument("--check", action="store_true", help="exit 1 if a packaged policy differs from its run")
    args = parser.parse_args(argv)
    if args.check:
        with tempfile.TemporaryDirectory() as scratch:
            stale = [name for name in pretrained.NAMES
                     if (cut(name, scratch) and same_folder(os.path.join(scratch, name), pretrained.folder(name)))]
        if stale:
            print(f"pretrained policies out of date with their runs: {', '.join(stale)}", file=sys.stderr)
            return 1
        return 0
    for name in pretrained.NAMES:
        record = cut(name, PACKAGE_DIR)
        print(f"{name}: member {record['member']} of {record['run']} at env step {record['env_steps']}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
