"""The Zemax reader and writer against Optiland's own ``.zmx`` reader (optional).

Optiland is not a tiwfs dependency: without it these tests skip.  They run the comparison of
``benchmarks/validate_zemax.py`` (EFL to 1e-5 relative, on-axis Noll Z1-Z37 to 3 % of the
largest term) on three systems: two files as OpticStudio writes them, read by both programs,
and the Hubble prescription written by ``write_zmx`` and read by Optiland.
"""

from __future__ import annotations

import importlib.util
import sys
from pathlib import Path

import pytest

from tiwfs.optics.raytrace.files.prescription import load_prescription
from tiwfs.optics.raytrace.files.zemax import load_zmx
from tiwfs.optics.raytrace.files.zemax_export import write_zmx

pytest.importorskip("optiland")

ROOT = Path(__file__).resolve().parents[4]
_spec = importlib.util.spec_from_file_location(
    "validate_zemax", ROOT / "benchmarks" / "validate_zemax.py"
)
validate = importlib.util.module_from_spec(_spec)
sys.modules["validate_zemax"] = validate  # its dataclass looks its module up there
_spec.loader.exec_module(validate)


@pytest.mark.filterwarnings("ignore")
@pytest.mark.parametrize("name", ["cooke_triplet.zmx", "eo_38398.zmx"])
def test_a_file_reads_the_same_in_tiwfs_and_optiland(name, tmp_path):
    path = validate.ZMX / name
    row = validate.compare(name, load_zmx(path, [validate.AGF]), path, tmp_path)
    assert row.efl_difference <= 1e-5
    # the defocus term agreeing means Optiland's own MAZH solve put the image where ours did
    assert row.zernike_difference <= 0.03


@pytest.mark.filterwarnings("ignore")
def test_an_exported_file_opens_in_optiland_with_the_same_efl_and_zernikes(tmp_path):
    system = load_prescription("optics/raytrace/examples/hubble.toml")
    row = validate.compare("hubble", system, write_zmx(system, tmp_path / "h.zmx"), tmp_path)
    assert row.efl_difference <= 1e-5
    assert row.zernike_difference <= 0.03
    assert row.optiland_efl == pytest.approx(57.61, rel=1e-4)  # Laikin's 57.6 m
