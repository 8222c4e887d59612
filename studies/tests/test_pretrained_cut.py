"""The package's pretrained policies are what `python -m studies.pretrained` cuts from the committed runs."""

import hashlib
import os

from jaxplan import provenance
from jaxplan.deploy import pretrained as packaged
from studies import pretrained


def test_the_packaged_policies_equal_their_runs_members():
    assert pretrained.main(["--check"]) == 0


def test_the_provenance_names_the_source_file_by_its_digest():
    for name in packaged.NAMES:
        record = packaged.provenance(name)
        source = os.path.join(provenance.REPO, pretrained.SOURCES[name], record["source_params"])
        with open(source, "rb") as f:
            assert hashlib.sha256(f.read()).hexdigest() == record["source_sha256"]
        with open(source + ".sha256") as f:  # the run's own digest of the same file
            assert f.read().strip() == record["source_sha256"]
