"""tiwfs.analysis.reporting.provenance: the versions a report records."""

import numpy as np
import pytest

from tiwfs.analysis.reporting.provenance import software_versions
from tiwfs.analysis.reporting.report import _tiwfs_text


def test_software_versions_tolerates_missing() -> None:
    versions = software_versions()
    for key in ("python", "numpy", "scipy", "astropy", "matplotlib", "tiwfs", "platform"):
        assert isinstance(versions[key], str) and versions[key]
    assert versions["numpy"] == np.__version__


@pytest.mark.parametrize(
    ("installed", "source", "header"),
    [
        ("0.1.0", "unknown", "0.1.0"),  # a wheel: no git checkout, and none claimed
        ("0.1.0", "abc123def456", "0.1.0 (git abc123def456)"),
        ("0.1.0", "abc123def456-dirty", "0.1.0 (git abc123def456-dirty)"),
        ("not installed", "abc123def456", "source tree, git abc123def456"),
        ("not installed", "unknown", "source tree, commit unknown"),
    ],
)
def test_the_report_header_names_the_version_and_a_commit_only_if_known(installed, source, header):
    assert _tiwfs_text({"tiwfs": installed, "tiwfs_source": source}) == header
