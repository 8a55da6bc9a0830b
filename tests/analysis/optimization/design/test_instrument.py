"""The instrument constraints of a reference-lens study: the delay line's reach, the fringes.

Truths: the layout code's own traced OPD between the arms (``at_wavelength(...).arms``) of a
design file written with the lens, the analytic visibility of a linear phase across a filter
(a sinc), finite differences, and ``tiwfs layout`` run on the written design.
"""

from __future__ import annotations

import math
from dataclasses import replace
from pathlib import Path

import casadi
import numpy as np
import pytest

from tiwfs.analysis.cli import main
from tiwfs.analysis.optimization.design import achromat
from tiwfs.analysis.optimization.design.instrument import (
    InstrumentSpec,
    band_opd,
    filter_samples,
    filter_visibility,
    instrument_rows,
)
from tiwfs.analysis.optimization.solver.models import prescription_arm
from tiwfs.configurations.design_file import load_design
from tiwfs.optics.raytrace.namespace import NUMPY, casadi_namespace

ROOT = Path(__file__).resolve().parents[4]
DESIGN = ROOT / "configurations/examples/intermediate_0p5m.toml"
STUDY = ROOT / "analysis/examples/optimize_achromat.toml"
#: The two glass centre thicknesses and the air gap between the elements.
VARIABLES = {"t1": (0, "thickness"), "gap": (1, "thickness"), "t3": (2, "thickness")}
SPEC = InstrumentSpec(stroke_margin=0.1, visibility=0.5, bandwidth=0.5e-9, samples=21)


@pytest.fixture(scope="module")
def lens():
    layout = load_design(DESIGN)
    surfaces = achromat.lens_surfaces(layout)
    system = achromat.lens_system(surfaces, layout.reference_radius, layout.wavelength)
    model = prescription_arm(system, VARIABLES, n=8, wavelengths=[650e-9], fields=[(0.0, 0.0)])
    return layout, surfaces, model


def _layout_with(folder: Path, surfaces, p):
    """The design file rewritten with the lens' thicknesses ``p`` and read back."""
    changed = list(surfaces)
    for (index, _), value in zip(VARIABLES.values(), p, strict=True):
        changed[index] = replace(changed[index], thickness=float(value))
    path = folder / "design.toml"
    path.write_text(achromat.design_text(DESIGN.read_text(), changed))
    return load_design(path)


@pytest.mark.parametrize("scale", [1.0, 0.6])
def test_the_glass_opd_is_the_layout_codes_opd_between_the_arms(lens, scale, tmp_path):
    """At the design's thicknesses and at 0.6 of the glass (the path balance re-solved by the
    layout for the new design), numpy and casadi give the layout code's traced OPD between
    the arms at 600 and 700 nm to 1e-12 m."""
    layout, surfaces, model = lens
    p = model.initial * np.array([scale, 1.0, scale])
    built = _layout_with(tmp_path, surfaces, p)
    symbol = casadi.MX.sym("p", 3)
    for wavelength in (600e-9, 700e-9):
        truth = built.at_wavelength(wavelength).arms.opd_between_arms
        assert abs(truth) > 1e-6  # microns of dispersion: a real test
        numeric = band_opd(model.numeric(p), wavelength, layout.wavelength)
        expression = band_opd(model.system_of(symbol), wavelength, layout.wavelength)
        symbolic = float(casadi.Function("f", [symbol], [expression])(p))
        assert numeric == pytest.approx(truth, abs=1e-12)
        assert symbolic == pytest.approx(truth, abs=1e-12)


def test_a_linear_phase_across_the_filter_gives_the_dirichlet_kernel():
    """A phase running linearly over the filter's ``N`` samples, ``w`` waves end to end: the
    mean of ``exp(i phase)`` is the Dirichlet kernel
    ``sin(pi w N / (N - 1)) / (N sin(pi w / (N - 1)))``."""
    centre, width = 650e-9, 0.5e-9
    spec = InstrumentSpec(bandwidth=width, samples=41)
    band = filter_samples(centre, spec)
    count = len(band)
    assert count == 41 and band[count // 2] == pytest.approx(centre, rel=1e-15)
    for slope in (200.0, 900.0, 1500.0):
        # OPD - OPD_c = slope (lambda - lambda_c) lambda / lambda_c: phase linear in lambda.
        opds = slope * (band - centre) * band / centre
        waves = slope * width / centre
        kernel = math.sin(math.pi * waves * count / (count - 1)) / (
            count * math.sin(math.pi * waves / (count - 1))
        )
        assert float(filter_visibility(list(opds), band, NUMPY)) == pytest.approx(
            abs(kernel), abs=1e-12
        )


def test_the_constraint_rows_have_the_gradient_of_finite_differences(lens):
    layout, _, model = lens
    arguments = (SPEC, (600e-9, 650e-9, 700e-9), layout.wavelength, 50e-6)
    symbol = casadi.MX.sym("p", 3)
    rows = instrument_rows(model, symbol, *arguments, casadi_namespace())
    assert "fringe_visibility_600nm" in rows and "delay_reach_700nm" in rows
    p = model.initial * np.array([0.9, 1.0, 0.8])
    for name, (expression, _, _) in rows.items():
        gradient = np.array(
            casadi.Function("g", [symbol], [casadi.gradient(expression, symbol)])(p)
        )
        gradient = gradient.ravel()
        for k in range(3):
            h = 1e-7 * max(abs(p[k]), 1e-3)
            plus, minus = p.copy(), p.copy()
            plus[k] += h
            minus[k] -= h
            numeric = (
                instrument_rows(model, plus, *arguments, NUMPY)[name][0]
                - instrument_rows(model, minus, *arguments, NUMPY)[name][0]
            ) / (2 * h)
            assert gradient[k] == pytest.approx(numeric, rel=1e-4, abs=1e-6 * abs(gradient).max())


def test_the_shipped_study_leaves_every_layout_check_holding(tmp_path, capsys):
    """The issue's acceptance: ``tiwfs optimize`` on the shipped study, then ``tiwfs layout
    DIR/design.toml --at-wavelength`` at the band's five wavelengths: no OUT OF RANGE, the
    reference arm at most 6.3 nm RMS at each."""
    out = tmp_path / "opt"
    assert main(["optimize", str(STUDY), "--out", str(out)]) == 0
    capsys.readouterr()
    wavelengths = ["600nm", "625nm", "650nm", "675nm", "700nm"]
    assert main(["layout", str(out / "design.toml"), "--at-wavelength", *wavelengths]) == 0
    printed = capsys.readouterr().out
    assert "OUT OF RANGE" not in printed
    rms = [float(line.split("WFE:")[1].split()[0]) for line in printed.splitlines()
           if line.strip().startswith("reference arm WFE")]  # fmt: skip
    assert len(rms) == 5
    for waves, wavelength in zip(rms, (600e-9, 625e-9, 650e-9, 675e-9, 700e-9), strict=True):
        assert waves * wavelength <= 6.3e-9


def test_a_design_the_delay_line_cannot_zero_fails_and_says_where(tmp_path, capsys):
    """The study without its instrument table and with the glass fixed, on the design with a
    delay line of 30 um stroke: the optimum's inter-arm OPD runs over the band by more than
    +-15 um (the glass the lens adds disperses), so the written design's delay line cannot
    zero it at the band's ends; the command names those checks and exits 1."""
    design = (ROOT / "configurations/examples/intermediate_0p5m.toml").read_text()
    assert 'stroke = "100 um"' in design
    (tmp_path / "short_stroke.toml").write_text(design.replace('"100 um"', '"30 um"'))
    text = STUDY.read_text().replace("../../configurations/examples/intermediate_0p5m.toml",
                                     str(tmp_path / "short_stroke.toml"))  # fmt: skip
    text = text.replace('"lens.1.thickness" = ["4 mm", "12 mm"]\n', "")
    text = text.replace('"lens.3.thickness" = ["2 mm", "12 mm"]\n', "")
    text = text[: text.index("[instrument]")] + text[text.index("[solver]") :]
    path = tmp_path / "study.toml"
    path.write_text(text)
    assert main(["optimize", str(path), "--out", str(tmp_path / "out")]) == 1
    printed = capsys.readouterr().out
    assert "layout_delay_in_range_700nm" in printed and "VIOLATED" in printed
    violated = [line for line in printed.splitlines() if "VIOLATED" in line]
    assert all("layout_delay_in_range" in line for line in violated), violated
    # tiwfs layout, the command a user runs next, prints the same wavelength OUT OF RANGE
    # and exits 1 naming it.
    assert main(["layout", str(tmp_path / "out/design.toml"), "--at-wavelength", "700nm"]) == 1
    captured = capsys.readouterr()
    assert "OUT OF RANGE" in captured.out and "at 700.00 nm" in captured.err


@pytest.mark.parametrize(
    ("table", "message"),
    [
        ("[instrument]\nstroke_margin = 1.5\n", "stroke_margin = 1.5: must be <= 0.9"),
        ("[instrument]\nvisibilty = 0.5\n", "visibilty = 0.5: unknown key"),
    ],
)
def test_bad_instrument_input_names_the_key(tmp_path, capsys, table, message):
    text = STUDY.read_text().replace("../../configurations", str(ROOT / "configurations"))
    text = text[: text.index("[instrument]")] + table + "\n" + text[text.index("[solver]") :]
    path = tmp_path / "study.toml"
    path.write_text(text)
    assert main(["optimize", str(path), "--out", str(tmp_path / "out")]) != 0
    assert message in capsys.readouterr().err


def test_the_visibility_floor_of_a_filter_is_reached_only_for_narrow_ones():
    """Through the shipped lens' glass the fringe phase turns by about 1.2 waves per nm of
    filter (d OPD / d lambda about -800 against lambda): a 0.5 nm filter keeps most of the
    visibility, a 2 nm one loses it (the sinc of the phase run, from the layout code)."""
    layout = load_design(DESIGN)
    narrow, wide = (InstrumentSpec(bandwidth=w, samples=41) for w in (0.5e-9, 2e-9))
    values = {}
    for name, spec in (("narrow", narrow), ("wide", wide)):
        band = filter_samples(700e-9, spec)
        opds = [layout.at_wavelength(float(w)).arms.opd_between_arms for w in band]
        values[name] = float(filter_visibility(opds, band, NUMPY))
        slope = (opds[-1] - opds[0]) / (band[-1] - band[0])
        run = slope * spec.bandwidth / 700e-9  # waves the phase turns across the filter
        assert values[name] == pytest.approx(abs(np.sinc(run)), abs=0.05)
    assert values["narrow"] > 0.8 > 0.2 > values["wide"]
    assert math.isfinite(values["wide"])
