"""The text of a layout's summary: every figure shown, WFE and Zernike terms in waves."""

import pytest

from tiwfs.configurations.design_file import load_design
from tiwfs.configurations.summary import format_layout_summary

WAVELENGTH = 500e-9


def summary(in_range: bool = True, **extra) -> dict:
    """A made-up summary with round numbers, SI units, as Layout.summary returns them."""
    return {
        "layout": "fizeau",
        "wavelength": WAVELENGTH,
        "baseline": 1.0,
        "pupil_radius": 0.25,
        "reference_radius": 0.025,
        "amplitude_ratio": 0.9409,
        "main_reflections": 2,
        "reference_reflections": 6,
        "opd_between_arms": 2e-6,
        "path_balance": 0.2,
        "zeroing_setting": {
            "name": "delay_setting",
            "setting": -1e-6,
            "residual": 1e-12,
            "in_range": in_range,
        },
        "main_first_order": {"efl": 5.0, "bfl": 1.2, "f_number": 10.0},
        "main": {
            "rms_wfe": 0.1 * WAVELENGTH,
            "rms_wfe_tilt_removed": 0.05 * WAVELENGTH,
            "zernike": {j: j * 0.01 * WAVELENGTH for j in range(1, 8)},
        },
        "reference": {
            "rms_wfe": 0.002 * WAVELENGTH,
            "rms_wfe_tilt_removed": 0.001 * WAVELENGTH,
            "zernike": {1: -0.25 * WAVELENGTH},
        },
        **extra,
    }


def test_every_figure_is_shown_in_si_units_or_waves():
    lines = format_layout_summary(summary()).splitlines()
    assert lines[:6] == [
        "fizeau layout at 500.00 nm",
        "  main arm: EFL 5 m, BFL 1.2 m, f/10",
        "  R = 0.25 m, r = 0.025 m, B = 1 m",
        "  C_A = 0.9409 (2 mirrors in the main arm, 6 in the reference arm)",
        "  OPD between arms 2e-06 m (reference minus main chief-ray path; the main arm adds a "
        "fixed 0.2 m to balance)",
        "  to zero it: delay_setting = -1e-06 m, leaving 1e-12 m",
    ]
    assert (
        lines[6] == "  main arm WFE: 0.10000 waves RMS, piston removed (0.05000 with tilt removed)"
    )
    # The piston apart (a path, not an aberration), then the other terms in waves, six a line.
    assert lines[7].startswith("    piston Z1 +0.01000 waves (mean path against the main chief ray")
    assert lines[8] == "    " + "  ".join(f"Z{j:>2} +{j * 0.01:.5f}" for j in range(2, 8))
    reference = "  reference arm WFE: 0.00200 waves RMS, piston removed (0.00100 with tilt removed)"
    assert lines[9] == reference
    assert lines[10].startswith("    piston Z1 -0.25000 waves")
    assert len(lines) == 11


def test_a_zeroing_setting_out_of_range_is_flagged():
    assert format_layout_summary(summary()).count("OUT OF RANGE") == 0
    line = format_layout_summary(summary(in_range=False)).splitlines()[5]
    assert line.endswith("leaving 1e-12 m  OUT OF RANGE")


def test_the_fibre_coupling_is_shown_where_the_layout_has_one():
    lines = format_layout_summary(summary(coupling_efficiency=0.71234)).splitlines()
    assert lines[6] == "  fibre coupling efficiency 0.7123"


def test_a_real_layouts_summary_formats():
    layout = load_design("configurations/examples/fizeau_0p5m.toml")
    text = format_layout_summary(layout.summary(terms=4))
    assert text.startswith(f"fizeau layout at {layout.arms.wavelength * 1e9:.2f} nm")
    assert text.count("Z 4") == 2  # one per arm
    assert "Z 5" not in text


def test_away_from_its_wavelength_the_reference_piston_is_the_opd_between_arms():
    # The issue-24 reading: a Z1 of tens of waves beside an RMS of thousandths.  It is the
    # arm's mean path, so it matches the chief-ray OPD between arms to a small fraction.
    layout = load_design("configurations/examples/michelson_0p5m.toml").at_wavelength(600e-9)
    numbers = layout.summary(terms=4)
    piston = numbers["reference"]["zernike"]["1"] - numbers["main"]["zernike"]["1"]
    assert abs(numbers["opd_between_arms"]) > 10 * 600e-9
    assert piston == pytest.approx(numbers["opd_between_arms"], rel=0.02)
    text = format_layout_summary(numbers)
    waves = numbers["reference"]["zernike"]["1"] / 600e-9
    assert f"    piston Z1 {waves:+.5f} waves (mean path against the main chief ray" in text
    assert "Z 1" not in text


@pytest.mark.parametrize("missing", ["main_first_order", "zeroing_setting", "reference"])
def test_an_incomplete_summary_names_what_is_missing(missing):
    incomplete = summary()
    del incomplete[missing]
    with pytest.raises(KeyError, match=missing):
        format_layout_summary(incomplete)
