"""``tiwfs layout``: a design's summary as text and JSON, its 3-D export, clean errors."""

import json

import pytest
import trimesh
from cli_helpers import fails, rejected_by_argparse, run_json

from tiwfs.analysis.cli import main
from tiwfs.configurations.design_file import load_design
from tiwfs.configurations.summary import format_layout_summary

FIZEAU = "configurations/examples/fizeau_0p5m.toml"
MICHELSON = "configurations/examples/michelson_0p5m.toml"


@pytest.fixture(scope="module")
def fizeau_summary():
    return load_design(FIZEAU).summary(terms=11)


def test_layout_json_is_the_layout_summary(capsys, fizeau_summary):
    printed = run_json(capsys, ["layout", FIZEAU, "--json"])
    assert printed == json.loads(json.dumps(fizeau_summary))
    assert printed["layout"] == "fizeau"
    assert printed["wavelength"] == pytest.approx(632.8e-9)
    assert list(printed["main"]["zernike"]) == [str(j) for j in range(1, 12)]


def test_layout_text_is_the_formatted_summary(capsys, fizeau_summary):
    capsys.readouterr()
    assert main(["layout", FIZEAU]) == 0
    assert capsys.readouterr().out == format_layout_summary(fizeau_summary) + "\n"


def test_layout_terms_option_sets_the_zernike_count(capsys):
    printed = run_json(capsys, ["layout", MICHELSON, "--json", "--terms", "4"])
    assert list(printed["reference"]["zernike"]) == ["1", "2", "3", "4"]
    assert 0 < printed["coupling_efficiency"] <= 0.8145  # the clear-pupil maximum


def test_layout_export_writes_an_stl_of_the_layout(tmp_path, capsys):
    path = tmp_path / "fizeau.stl"
    capsys.readouterr()
    assert main(["layout", FIZEAU, "--export", str(path)]) == 0
    assert capsys.readouterr().out.endswith(f"wrote {path}\n")
    mesh = trimesh.load(path)
    # The scene spans the telescope: at least its 0.5 m primary across.
    assert max(mesh.extents) > 0.5


def test_layout_bad_input_is_a_clean_error(tmp_path, capsys):
    err = fails(capsys, ["layout", str(tmp_path / "absent.toml")])
    assert "absent.toml" in err
    err = rejected_by_argparse(capsys, ["layout", FIZEAU, "--terms", "0"])
    assert "argument --terms: must be >= 1, got 0" in err


def test_layout_exports_each_arm_as_toml_and_zmx_that_trace_alike(tmp_path, capsys):
    import numpy as np

    from tiwfs.optics.raytrace.files.prescription import load_prescription
    from tiwfs.optics.raytrace.files.zemax import load_zmx
    from tiwfs.optics.raytrace.launch import launch
    from tiwfs.optics.raytrace.paraxial import first_order

    design = "configurations/examples/fizeau_0p5m.toml"
    assert main(["layout", design, "--export-prescriptions", str(tmp_path)]) == 0
    arms = load_design(design).arms
    for name in ("main", "reference"):
        original = getattr(arms, name)
        for system in (
            load_prescription(tmp_path / f"{name}.toml"),
            load_zmx(tmp_path / f"{name}.zmx"),
        ):
            assert first_order(system).efl == pytest.approx(first_order(original).efl, rel=1e-12)
            assert len(system.surfaces) == len(original.surfaces)
    # the reference arm is traced through pupil points about reference_center
    r = arms.reference.entrance_pupil_diameter / 2
    grid = np.linspace(-0.7 * r, 0.7 * r, 5)
    x, y = np.meshgrid(grid + arms.reference_center[0], grid + arms.reference_center[1])
    expected = launch(arms.reference, x, y, (0.0, 0.0), None)
    found = launch(load_zmx(tmp_path / "reference.zmx"), x, y, (0.0, 0.0), None)
    assert expected.valid.all() and found.valid.all()
    assert np.allclose(found.position, expected.position, rtol=0, atol=1e-15)
    assert f"wrote {tmp_path / 'main.zmx'}" in capsys.readouterr().out


INTERMEDIATE = "configurations/examples/intermediate_0p5m.toml"


def test_layout_at_wavelength_sees_the_built_lens_off_its_design_wavelength(capsys):
    """At its design wavelength the built layout is the design itself; away from it the two
    N-BK7 singlets of the reference arm are no longer corrected (glass disperses), so its
    WFE grows on both sides of the design wavelength."""
    design = run_json(capsys, ["layout", INTERMEDIATE, "--json"])
    seen = run_json(
        capsys, ["layout", INTERMEDIATE, "--json", "--at-wavelength", "600 nm", "632.8nm", "700nm"]
    )
    assert [s["wavelength"] for s in seen] == pytest.approx([600e-9, 632.8e-9, 700e-9])
    assert seen[1]["reference"]["rms_wfe"] == pytest.approx(
        design["reference"]["rms_wfe"], rel=1e-9
    )
    assert seen[0]["reference"]["rms_wfe"] > 10 * seen[1]["reference"]["rms_wfe"]
    assert seen[2]["reference"]["rms_wfe"] > 10 * seen[1]["reference"]["rms_wfe"]


def test_layout_at_wavelength_outside_the_range_names_the_option(capsys):
    message = rejected_by_argparse(capsys, ["layout", INTERMEDIATE, "--at-wavelength", "600"])
    assert "--at-wavelength" in message and "--wavelength-limits" in message


def test_a_delay_line_out_of_range_exits_1_naming_the_wavelength(capsys):
    # The intermediate layout's reference lens is chromatic: at 450 nm its arm's path
    # differs from the design wavelength's by more than the 100 um stroke can take up.
    assert main(["layout", "configurations/examples/intermediate_0p5m.toml"]) == 0
    capsys.readouterr()
    status = main(
        ["layout", "configurations/examples/intermediate_0p5m.toml", "--at-wavelength", "450nm",
         "650nm", "900nm"]
    )  # fmt: skip
    captured = capsys.readouterr()
    assert status == 1
    assert captured.out.count("OUT OF RANGE") == 2
    assert "cannot zero the OPD between arms within its stroke at 450.00 nm" in captured.err
    assert "900.00 nm" in captured.err and "650.00 nm" not in captured.err
