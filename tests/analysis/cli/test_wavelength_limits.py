"""Issue 17: a wavelength outside 100 nm to 30 um is refused "unless the user says otherwise":
``--wavelength-limits LOW HIGH`` on the command line, ``wavelength_limits = [LOW, HIGH]`` at
the top of a design, prescription or study file."""

from pathlib import Path

import pytest
from cli_helpers import fails, rejected_by_argparse

from tiwfs.analysis.cli import main
from tiwfs.analysis.tolerancing.study import load_study
from tiwfs.configurations.design_file import load_design
from tiwfs.optics.io.fits_io import read_frame
from tiwfs.optics.io.toml_input import InputError
from tiwfs.optics.raytrace.files.prescription import load_prescription

FIZEAU = Path("configurations/examples/fizeau_0p5m.toml")
STUDY = Path("analysis/examples/fizeau_tolerances.toml")
SINGLET = Path("optics/raytrace/examples/singlet.toml")
# Extreme ultraviolet (EUV lithography's 13.5 nm) and far infrared: real, but far from the
# default range, where a unit slip is likelier than an instrument.
EUV = '"13.5 nm"'


def _design(tmp_path, limits=""):
    text = FIZEAU.read_text().replace('wavelength = "632.8 nm"', f"wavelength = {EUV}")
    path = tmp_path / "euv.toml"
    path.write_text(limits + text)
    return path


def test_a_design_outside_the_default_range_is_refused_and_says_how_to_allow_it(tmp_path):
    with pytest.raises(InputError, match=r"wavelength = '13.5 nm': must lie in \[1e-07 m"):
        load_design(_design(tmp_path))
    with pytest.raises(InputError, match="wavelength_limits"):
        load_design(_design(tmp_path))


def test_the_design_key_allows_it(tmp_path):
    path = _design(tmp_path, 'wavelength_limits = ["10 nm", "1 um"]\n')
    assert load_design(path).wavelength == pytest.approx(13.5e-9)


def test_the_callers_limits_allow_it_and_take_precedence(tmp_path):
    assert load_design(_design(tmp_path), (10e-9, 1e-6)).wavelength == pytest.approx(13.5e-9)
    # A narrower range from the file cannot overrule the user's own on the command line.
    path = _design(tmp_path, 'wavelength_limits = ["100 nm", "1 um"]\n')
    assert load_design(path, (10e-9, 1e-6)).wavelength == pytest.approx(13.5e-9)


@pytest.mark.parametrize(
    ("value", "why"),
    [('["1 um", "10 nm"]', "0 < LOW < HIGH"), ('["10 nm"]', "expected"), ("[0, 1]", "needs")],
)
def test_bad_limits_name_the_key(tmp_path, value, why):
    with pytest.raises(InputError, match=f"wavelength_limits = .*{why}"):
        load_design(_design(tmp_path, f"wavelength_limits = {value}\n"))


def test_a_prescription_takes_the_key(tmp_path):
    text = SINGLET.read_text()
    path = tmp_path / "far_ir.toml"
    path.write_text(text.replace('["587.6 nm", "486.1 nm", "656.3 nm"]', '["50 um"]'))
    with pytest.raises(InputError, match="wavelengths"):
        load_prescription(path)
    path.write_text('wavelength_limits = ["1 um", "100 um"]\n' + path.read_text())
    assert load_prescription(path).wavelengths == pytest.approx([50e-6])


def test_a_studys_key_applies_to_its_design(tmp_path):
    design = _design(tmp_path)
    text = STUDY.read_text().replace(
        'design = "../../configurations/examples/fizeau_0p5m.toml"', f'design = "{design}"'
    )
    study = tmp_path / "study.toml"
    study.write_text(text)
    with pytest.raises(InputError, match="euv.toml"):
        load_study(study)
    study.write_text('wavelength_limits = ["10 nm", "1 um"]\n' + text)
    assert load_study(study).study.layout.wavelength == pytest.approx(13.5e-9)


def test_the_command_line_option(tmp_path, capsys):
    design = str(_design(tmp_path))
    assert "wavelength_limits" in fails(capsys, ["layout", design])
    assert main(["layout", design, "--wavelength-limits", "10 nm", "1 um"]) == 0
    out = str(tmp_path / "f.fits")
    small = ["simulate", "--out", out, "--n", "128", "--pupil-samples", "24"]
    err = rejected_by_argparse(capsys, [*small, "--wavelength", "50 nm"])
    assert "argument --wavelength: 5e-08 m is outside the plausible range [1e-07 m, 3e-05 m]" in err
    assert "--wavelength-limits LOW HIGH allows others" in err
    # The order of the options does not matter: the range is checked once all are read.
    argv = [*small, "--wavelength", "50 nm", "--wavelength-limits", "10 nm", "1 um"]
    assert main(argv) == 0
    # The frame's WAVELEN card is checked against the same range when it is read back.
    assert "WAVELEN" in fails(capsys, ["retrieve", out])
    assert read_frame(out, wavelengths=(10e-9, 1e-6)).sampling.wavelength == pytest.approx(5e-8)
    assert main(["retrieve", out, "--wavelength-limits", "10 nm", "1 um"]) == 0


def test_inverted_command_line_limits_are_refused(capsys):
    argv = ["layout", str(FIZEAU), "--wavelength-limits", "1 um", "10 nm"]
    assert "LOW 1e-06 m must be below HIGH 1e-08 m" in rejected_by_argparse(capsys, argv)
