"""The pretrained policies shipped with the package: one member each of a committed run, played by name."""

import json
import os

import pytest

from jaxplan.cli import evaluate
from jaxplan.deploy import pretrained, run_policy

pytestmark = pytest.mark.slow


def test_each_pretrained_policy_is_a_one_member_run_folder_with_its_provenance():
    for name in pretrained.NAMES:
        folder = pretrained.folder(name)
        policy = run_policy.load(folder)  # checks the params file against its digest
        assert policy.members == 1 and policy.config.num_seeds == 1 and policy.config.init_params == ""
        record = pretrained.provenance(name)
        assert record["name"] == name and record["env_steps"] == policy.step
        assert len(record["source_sha256"]) == 64 and record["trained_on"] == "mixture"
    assert pretrained.provenance("mixture-noisy")["sensing"] and not pretrained.provenance("mixture-clean")["sensing"]
    # Both runs keep the Polyak average of their parameters and play it: so do their packaged members.
    assert all(pretrained.provenance(name)["average"] and run_policy.load(pretrained.folder(name)).average
               for name in pretrained.NAMES)


def test_an_unknown_name_is_refused_naming_the_shipped_ones():
    with pytest.raises(ValueError, match="not shipped; the package has mixture-clean, mixture-noisy"):
        pretrained.folder("mixture-best")


def test_jaxplan_evaluate_plays_a_pretrained_policy_by_name(tmp_path, capsys):
    """The README's first try without training: 20 validation episodes of crossing (videos are the same code
    for any policy: tests/test_evaluate_cli.py films them)."""
    out = str(tmp_path / "try")
    assert evaluate.main(["--policy", "pretrained:mixture-clean", "--episodes", "20", "--scenarios", "crossing",
                          "--out", out]) == 0
    with open(os.path.join(out, "results.json")) as f:
        results = json.load(f)
    entry = results["methods"]["pretrained:mixture-clean"]
    assert results["split"] == "validation" and entry["source"]["run_dir"] == "pretrained:mixture-clean"
    assert entry["scenarios"]["crossing"]["episodes"] == 20
    # The member's own check gave it 100% on crossing's validation episodes; 20 of them must not fall far below.
    assert entry["scenarios"]["crossing"]["success_rate"] >= 0.9


def test_every_packaged_file_is_package_data():
    """A non-editable install ships only what pyproject.toml's package-data names: every file of every packaged
    policy must match one of its patterns."""
    import fnmatch
    import tomllib

    root = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
    with open(os.path.join(root, "pyproject.toml"), "rb") as f:
        patterns = tomllib.load(f)["tool"]["setuptools"]["package-data"]["jaxplan"]
    package = os.path.join(root, "jaxplan")
    shipped = [os.path.relpath(os.path.join(folder, file), package) for name in pretrained.NAMES
               for folder, _, files in os.walk(pretrained.folder(name)) for file in files]
    assert shipped and any("params_ema" in path for path in shipped)
    missing = [path for path in shipped if not any(fnmatch.fnmatch(path, p) for p in patterns)]
    assert not missing, missing
