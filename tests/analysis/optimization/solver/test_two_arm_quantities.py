"""Quantities of both arms of a layout: the OPD between the arms (both arms traced
symbolically), C_A and the Michelson's fibre coupling, checked against the layout code."""

from __future__ import annotations

import json
from pathlib import Path

import casadi
import numpy as np
import pytest

from tiwfs.analysis.cli import main
from tiwfs.analysis.optimization.solver.models import layout_arm
from tiwfs.analysis.optimization.solver.quantities import Quantity
from tiwfs.configurations.design_file import load_design

ROOT = Path(__file__).resolve().parents[4]
EXAMPLES = ROOT / "configurations/examples"

#: (design, fixed start perturbation, variables, a perturbed point of them). The
#: intermediate's reference lens is solved for the telescope's EFL, so its M2 despace can't
#: be a variable of the OPD (test below): it is the start instead.
CASES = {
    "fizeau": (
        "fizeau_0p5m",
        {},
        ["m2_despace", "delay_error", "ref_m2_decenter_x", "m2_decenter_x"],
        [20e-6, 3e-6, 10e-6, 20e-6],
    ),
    "intermediate": (
        "intermediate_0p5m",
        {"m2_despace": 20e-6},
        ["delay_error", "m2_decenter_x", "lens_despace"],
        [3e-6, 20e-6, 100e-6],
    ),
    "michelson": ("michelson_0p5m", {}, ["stretch_error", "m2_decenter_x"], [3e-6, 20e-6]),
}


def model_of(case: str):
    """The case's start layout and its main arm with the variables (a tiny pupil grid: the
    two-arm quantities use chief rays only)."""
    design, start, names, point = CASES[case]
    layout = load_design(EXAMPLES / f"{design}.toml")
    layout = layout.perturbed(**start) if start else layout
    return layout, layout_arm(layout, "main", names, n=4), np.array(point)


def opd_function(model):
    """casadi ``p -> (opd_between_arms, its gradient)``."""
    p = casadi.MX.sym("p", len(model.names))
    expression = Quantity("opd_between_arms").expression(model, p)
    return casadi.Function("opd", [p], [expression, casadi.gradient(expression, p)])


def layout_opd(layout, names, p) -> float:
    """The layout code's own OPD between the arms at ``p`` (added to the start)."""
    own = layout.perturbation
    values = {n: own.get(n, 0.0) + float(v) for n, v in zip(names, p, strict=True)}
    return layout.perturbed(**values).arms.opd_between_arms


@pytest.mark.parametrize("case", list(CASES))
def test_the_opd_between_arms_equals_the_layout_code_at_the_start_and_perturbed(case):
    layout, model, point = model_of(case)
    function = opd_function(model)
    for p in (np.zeros(point.size), point):
        value = float(function(p)[0])
        assert value == pytest.approx(layout_opd(layout, model.names, p), abs=1e-12)
        assert value == pytest.approx(Quantity("opd_between_arms").value(model, p), abs=1e-12)
    # The start's value is what `tiwfs layout` prints for the design.
    assert float(function(np.zeros(point.size))[0]) == pytest.approx(
        layout.summary(terms=1, n=8)["opd_between_arms"], abs=1e-12
    )


def test_the_balanced_designs_have_no_opd_and_a_perturbed_one_does():
    for case in ("fizeau", "michelson"):
        layout, model, point = model_of(case)
        # The path balance zeroes the nominal design (rounding of metres of path).
        assert abs(float(opd_function(model)(np.zeros(point.size))[0])) < 1e-14
    layout, model, point = model_of("fizeau")
    # 20 um of M2 despace alone changes the path between the arms by microns.
    assert abs(float(opd_function(model)([20e-6, 0, 0, 0])[0])) > 1e-6


@pytest.mark.parametrize("case", list(CASES))
def test_the_opd_gradient_equals_finite_differences_of_the_layout_code(case):
    layout, model, point = model_of(case)
    gradient = np.asarray(opd_function(model)(point)[1]).ravel()
    step = 1e-7
    for k, name in enumerate(model.names):
        dp = np.eye(point.size)[k] * step
        fd = (
            layout_opd(layout, model.names, point + dp)
            - layout_opd(layout, model.names, point - dp)
        ) / (2 * step)
        assert gradient[k] == pytest.approx(fd, rel=1e-5, abs=1e-9), name
        if name in ("delay_error", "stretch_error"):
            # A pure optical delay in the reference arm: d OPD / d delay is exactly 1.
            assert gradient[k] == pytest.approx(1.0, abs=1e-9)


def test_a_variable_moving_the_other_arm_non_affinely_is_refused_by_name():
    layout = load_design(EXAMPLES / "intermediate_0p5m.toml")
    # The main arm alone takes M2 despace (its RMS WFE is a valid study) ...
    model = layout_arm(layout, "main", ["m2_despace"], n=4)
    # ... but the reference lens is solved for the EFL the despace changes.
    with pytest.raises(ValueError, match="opd_between_arms: the reference arm: degree of free"):
        Quantity("opd_between_arms").expression(model, casadi.MX.sym("p", 1))


def test_c_a_and_the_coupling_are_the_layouts_constants():
    layout, model, _ = model_of("fizeau")
    p = casadi.MX.sym("p", len(model.names))
    value = Quantity("amplitude_ratio").expression(model, p)
    # eq. 8a: two main-arm mirrors, six in the reference arm (delay line, M1', M2').
    assert value == pytest.approx(layout.reflectivity**2, rel=1e-15)
    assert value == layout.arms.amplitude_ratio
    layout, model, point = model_of("michelson")
    p = casadi.MX.sym("p", len(model.names))
    assert Quantity("coupling_efficiency").expression(model, p) == layout.coupling
    assert Quantity("amplitude_ratio").expression(model, p) == layout.arms.amplitude_ratio
    assert Quantity("coupling_efficiency").value(model, point) == layout.coupling


def test_the_coupling_through_variables_is_refused_not_faked():
    layout = load_design(EXAMPLES / "michelson_0p5m.toml")
    model = layout_arm(layout, "main", ["aux_defocus", "m2_decenter_x"], n=4)
    p = casadi.MX.sym("p", 2)
    for name in ("coupling_efficiency", "amplitude_ratio"):
        with pytest.raises(ValueError, match=rf"{name} depends on \['aux_defocus'\]"):
            Quantity(name).expression(model, p)


STUDY = """kind = "design"
design = "{design}"
arm = "main"
wavelengths = ["632.8 nm"]
grid = 8

[variables]
m2_despace = {{ bounds = ["-200 um", "200 um"], start = "20 um" }}
delay_error = ["-20 um", "20 um"]

[objective]
quantity = "rms_wfe"

[[constraint]]
quantity = "opd_between_arms"
equal = "0 m"

[[constraint]]
quantity = "{constant}"
at_least = 0.5
"""


def write_study(tmp_path: Path, constant: str = "amplitude_ratio") -> Path:
    path = tmp_path / "optimize.toml"
    design = EXAMPLES / "fizeau_0p5m.toml"
    path.write_text(STUDY.format(design=design, constant=constant))
    return path


def test_a_study_holding_the_arms_in_phase_solves_and_the_layout_code_agrees(tmp_path):
    out = tmp_path / "out"
    assert main(["optimize", str(write_study(tmp_path)), "--out", str(out)]) == 0
    results = json.loads((out / "results.json").read_text())
    final = {name: v["final"] for name, v in results["variables"].items()}
    # Refocusing M2 alone would leave the OPD it makes; the delay line takes it back.
    assert abs(final["m2_despace"]) < 0.5e-6
    written = load_design(out / "design.toml")
    assert abs(written.arms.opd_between_arms) < 1e-12
    assert abs(results["constraints"]["opd_between_arms"]["value"]) < 1e-12
    assert results["constraints"]["amplitude_ratio"]["value"] == written.arms.amplitude_ratio


def test_the_coupling_of_a_fizeau_is_an_error_naming_file_key_and_quantity(tmp_path, capsys):
    path = write_study(tmp_path, "coupling_efficiency")
    assert main(["optimize", str(path), "--out", str(tmp_path / "out")]) == 2
    error = capsys.readouterr().err
    assert str(path) in error and "quantity = 'coupling_efficiency'" in error
    assert "fizeau layout has no fibre coupling" in error and error.count("\n") == 1


def test_a_reference_arm_study_has_the_same_opd_between_arms():
    layout = load_design(EXAMPLES / "fizeau_0p5m.toml")
    names = ["ref_m2_decenter_x", "ref_m2_tilt_y", "delay_error"]
    model = layout_arm(layout, "reference", names, n=4)
    point = np.array([10e-6, 5e-6, -2e-6])
    value = float(opd_function(model)(point)[0])
    assert value == pytest.approx(layout_opd(layout, names, point), abs=1e-12)


def test_the_reference_lens_arm_has_no_two_arm_quantities(tmp_path, capsys):
    text = (ROOT / "analysis/examples/optimize_achromat.toml").read_text()
    old = '[objective]\nquantity = "rms_wfe"'
    assert old in text
    design = ROOT / "configurations/examples/intermediate_0p5m.toml"
    text = text.replace(old, '[objective]\nquantity = "opd_between_arms"')
    path = tmp_path / "optimize.toml"
    path.write_text(
        text.replace("../../configurations/examples/intermediate_0p5m.toml", str(design))
    )
    assert main(["optimize", str(path), "--out", str(tmp_path / "out")]) == 2
    error = capsys.readouterr().err
    assert "objective.quantity = 'opd_between_arms': opd_between_arms needs both arms" in error


def test_a_study_whose_variable_the_other_arm_cant_take_is_refused(tmp_path, capsys):
    path = write_study(tmp_path)
    text = path.read_text().replace("fizeau_0p5m", "intermediate_0p5m")
    path.write_text(text)
    assert main(["optimize", str(path), "--out", str(tmp_path / "out")]) == 2
    error = capsys.readouterr().err
    assert f"{path}: [variables]: opd_between_arms: the reference arm: " in error
    assert "m2_despace moves element" in error and error.count("\n") == 1
