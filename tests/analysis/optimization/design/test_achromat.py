"""Problem 1: the intermediate layout's reference lens made achromatic over 600-700 nm.

The shipped study runs once through ``tiwfs optimize --compare scipy``; its design file is then
read back and traced by the layout code, independently of the optimisation model."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from tiwfs.analysis.cli import main
from tiwfs.analysis.optimization.design import achromat
from tiwfs.configurations.design_file import load_design
from tiwfs.optics.raytrace.paraxial import first_order

ROOT = Path(__file__).resolve().parents[4]
STUDY = ROOT / "analysis/examples/optimize_achromat.toml"
LAMBDA_100 = 632.8e-9 / 100


@pytest.fixture(scope="module")
def run(tmp_path_factory) -> tuple[Path, dict]:
    out = tmp_path_factory.mktemp("achromat")
    assert main(["optimize", str(STUDY), "--out", str(out), "--compare", "scipy"]) == 0
    return out, json.loads((out / "results.json").read_text())


def test_the_optimised_lens_is_achromatic_to_lambda_over_100(run):
    _, results = run
    assert results["solver_status"].startswith("solved")
    assert results["objective_final"] <= LAMBDA_100
    assert results["objective_initial"] > 30 * LAMBDA_100  # the start is far from it
    assert all(c["satisfied"] for c in results["constraints"].values())


def test_the_written_design_confirms_it_at_each_wavelength(run):
    # The layout code traces the whole reference arm (delay line, periscope, lens) of the
    # design file the run wrote: each wavelength's RMS WFE is within lambda / 100.
    out, _ = run
    layout = load_design(out / "design.toml")
    for wavelength in (600e-9, 650e-9, 700e-9):
        summary = layout.at_wavelength(wavelength).summary(terms=4, n=32)
        assert summary["reference"]["rms_wfe"] <= LAMBDA_100


def test_the_lens_focal_length_equals_the_telescopes_to_1e6(run):
    out, _ = run
    layout = load_design(out / "design.toml")
    telescope = first_order(layout.arms.main).efl
    lens = achromat.lens_system(
        achromat.lens_surfaces(layout), layout.reference_radius, layout.wavelength
    )
    assert first_order(lens).efl == pytest.approx(telescope, rel=1e-6)
    assert telescope == pytest.approx(5.0, rel=1e-9)  # the 0.5 m F/10 telescope


def test_the_optimum_retraced_with_numpy_gives_the_casadi_objective(run):
    # The paths are 4.5 m long: float64 rounds them to ~5e-16 m, so at an optimum of ~1 nm
    # RMS the agreement is ~1e-7 relative, i.e. rounding, not a model difference.
    _, results = run
    difference = abs(results["objective_retraced_numpy"] - results["objective_final"])
    assert difference <= 1e-15


def test_scipy_on_the_same_problem_reaches_an_objective_no_better(run):
    _, results = run
    scipy = results["scipy"]
    assert scipy["method"] == "SLSQP"
    assert scipy["objective_final"] >= results["objective_final"] * (1 - 1e-6)
    assert scipy["seconds"] > 0 and scipy["speed_ratio"] > 0  # measured, never asserted


def test_glass_dispersion_left_between_the_arms_and_its_visibility(run):
    """The band's white-light visibility against a brute-force scan: 401 wavelengths traced
    by the layout code (no interpolation), delays every 0.2 um over +-600 um; the best is far
    beyond the delay line's +-50 um (the glass' group delay), and at the phase-zero setting
    the fringes over the whole band are gone."""
    out, results = run
    after = results["dispersion_after"]
    layout = load_design(out / "design.toml")
    lam = np.linspace(600e-9, 700e-9, 401)
    opd = np.array([layout.at_wavelength(float(w)).arms.opd_between_arms for w in lam])
    delays = np.linspace(-600e-6, 600e-6, 6001)
    visibility = np.abs(np.exp(2j * np.pi * (opd + delays[:, None]) / lam).mean(axis=1))
    assert after["visibility_best"] == pytest.approx(visibility.max(), abs=0.01)
    assert after["delay_best"] == pytest.approx(delays[visibility.argmax()], abs=2e-6)
    assert abs(after["delay_best"]) > 50e-6
    assert after["visibility_phase_zero"] < 0.05 < after["visibility_best"]


def test_numpy_objective_equals_casadi_to_1e9_away_from_the_optimum():
    from tiwfs.analysis.optimization.solver.models import prescription_arm
    from tiwfs.analysis.optimization.solver.quantities import Quantity

    layout = load_design(ROOT / "configurations/examples/intermediate_0p5m.toml")
    system = achromat.lens_system(
        achromat.lens_surfaces(layout), layout.reference_radius, layout.wavelength
    )
    model = prescription_arm(
        system,
        {"c1": (0, "curvature"), "d": (1, "thickness")},
        n=16,
        wavelengths=np.linspace(600e-9, 700e-9, 5),
        fields=[(0.0, 0.0)],
    )
    quantity = Quantity("rms_wfe")
    import casadi

    p = casadi.MX.sym("p", 2)
    symbolic = casadi.Function("f", [p], [quantity.expression(model, p)])
    point = model.initial * [1.001, 0.999]
    assert float(symbolic(point)) == pytest.approx(quantity.value(model, point), rel=1e-9)


def test_each_glass_pairs_run_is_recorded_from_its_own_start(run):
    """The convergence figure draws one line per pair: each pair's history is its own run,
    ending at that pair's reported objective, the best pair's the outcome's."""
    _, results = run
    pairs = results["pairs"]
    assert len(pairs) == 2
    for pair in pairs.values():
        assert pair["history"]["objective"][-1] == pytest.approx(pair["objective_final"])
    assert pairs[results["glass_pair"]]["history"] == results["history"]


def test_the_lens_maps_have_a_colour_scale_and_rms_per_wavelength():
    """Before the achromatisation the lens's OPD differs by a factor ~4 across the band: each
    map on its own scale (the largest |OPD| of that map), its RMS in its title."""
    from tiwfs.analysis.optimization.design.report import lens_maps_figure
    from tiwfs.optics.raytrace.wavefront import pupil_map

    layout = load_design(ROOT / "configurations/examples/intermediate_0p5m.toml")
    system = achromat.lens_system(
        achromat.lens_surfaces(layout), layout.reference_radius, layout.wavelength
    )
    wavelengths = [600e-9, 650e-9, 700e-9]
    figure = lens_maps_figure([system, system], wavelengths)
    panels = [axes for axes in figure.axes if axes.images]
    assert len(panels) == 6
    peaks = []
    for axes, w in zip(panels[:3], wavelengths, strict=True):
        opd = pupil_map(system, 64, wavelength=w)
        values = opd.opd[opd.mask] * 1e9
        peak = np.abs(values).max()
        assert axes.images[0].get_clim() == pytest.approx((-peak, peak))
        rms = np.sqrt(np.mean(values**2))
        assert f"RMS {rms:.3g} nm" in axes.get_title()
        peaks.append(peak)
    assert max(peaks) > 3 * min(peaks)  # a shared scale would flatten the smallest
