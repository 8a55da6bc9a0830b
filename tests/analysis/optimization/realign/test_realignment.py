"""Problem 3 of issue 12: realigning M2 from the sensor's measurement.

The truths: the numpy ray trace of the perturbed layout (its Zernike terms, by finite
differences for the Jacobian), the traced residual after the loop, and the example tolerance
study's own criterion (the sensor's error on the nominal design).
"""

from __future__ import annotations

import math
import tomllib
from pathlib import Path

import casadi
import numpy as np
import pytest

from tiwfs.analysis.optimization.realign.measurement import NULLED, Sensor
from tiwfs.analysis.optimization.realign.run import run_study
from tiwfs.analysis.optimization.realign.solve import Realigner
from tiwfs.analysis.optimization.realign.study import load_realign_study, sigma
from tiwfs.analysis.tolerancing.analyses import Tolerance
from tiwfs.configurations.design_file import load_design
from tiwfs.optics.io.toml_input import InputError, TomlDocument
from tiwfs.optics.pupil import zernike
from tiwfs.optics.pupil.grid import PupilGrid

ROOT = Path(__file__).resolve().parents[4]
EXAMPLE = ROOT / "analysis" / "examples" / "optimize_realign.toml"
DESIGN = ROOT / "configurations" / "examples" / "fizeau_0p5m.toml"
ARCSEC = math.pi / 180 / 3600
SCALES = {"m2_decenter_x": 30e-6, "m2_decenter_y": 30e-6, "m2_tilt_x": 35 * ARCSEC,
          "m2_tilt_y": 35 * ARCSEC, "m2_despace": 75e-6}  # fmt: skip


@pytest.fixture(scope="module")
def nominal():
    return load_design(DESIGN)


@pytest.fixture(scope="module")
def realigner(nominal):
    return Realigner(nominal, SCALES)


def numpy_terms(layout, js=NULLED, n: int = 24) -> np.ndarray:
    """The main arm's Zernike terms by the numpy trace, on the symbolic grid's samples."""
    radius = layout.arms.geometry.pupil_radius
    x, y = PupilGrid(n, 2 * radius / (n - 2)).mesh()
    values, valid = layout.arms.main_map(x, y)
    mask = valid & (x**2 + y**2 <= radius**2)
    return zernike.fit(values, mask, x, y, radius, list(js))


def test_model_jacobian_equals_finite_differences_of_the_numpy_trace(nominal, realigner):
    """casadi's exact Jacobian of the nulled terms against central differences of the numpy
    trace of the perturbed layout, at a misaligned point (steps of 1e-3 of each scale)."""
    names = realigner.names
    p = casadi.MX.sym("p", len(names))
    jacobian = casadi.Function("j", [p], [casadi.jacobian(realigner.terms(p), p)])
    at = np.array([1e-5, -5e-6, 20 * ARCSEC, -10 * ARCSEC, 3e-5])
    exact = np.array(jacobian(at))
    for k, name in enumerate(names):
        h = 1e-3 * SCALES[name]
        plus = {**dict(zip(names, at, strict=True)), name: at[k] + h}
        minus = {**dict(zip(names, at, strict=True)), name: at[k] - h}
        numeric = numpy_terms(nominal.perturbed(**plus)) - numpy_terms(nominal.perturbed(**minus))
        # Entries far below the column's largest are second order: there the differences
        # of two traces carry round-off, so they are compared to 1e-5 of that largest.
        scale = np.abs(exact[:, k]).max()
        np.testing.assert_allclose(exact[:, k], numeric / (2 * h), rtol=1e-5, atol=1e-5 * scale)


def test_solved_objective_re_traced_with_numpy(nominal, realigner):
    """The IPOPT estimate's objective, recomputed from the numpy trace at that estimate,
    equals casadi's to 1e-9 relative; and the estimate reproduces terms made by a known
    motion (focus and coma to 1 %)."""
    truth = {"m2_decenter_x": 2e-5, "m2_tilt_y": 15 * ARCSEC, "m2_despace": 4e-5}
    measured = numpy_terms(nominal.perturbed(**truth))
    estimate, outcome = realigner.estimate(measured)
    assert outcome.solver_status.startswith("solved"), outcome.solver_status
    at = numpy_terms(nominal.perturbed(**dict(zip(realigner.names, estimate, strict=True))))
    misfit = np.sum(((at - measured) / 1e-9) ** 2)
    penalty = realigner.regularization * np.sum((estimate / realigner.scales) ** 2)
    assert misfit + penalty == pytest.approx(outcome.objective_final, rel=1e-9)
    np.testing.assert_allclose(at, measured, rtol=0.01, atol=0.01 * np.abs(measured).max())
    # Within the bounds (+-4 scales) it lands on.
    assert np.all(np.abs(estimate) <= realigner.bound * realigner.scales * (1 + 1e-9))


def test_sensor_measures_coma_only_after_re_pointing(nominal):
    """A decentered M2 tilts the reference image off the main one; re-pointed (as the
    sensor does before each frame), the retrieved coma is the traced coma to 15 %."""
    layout = nominal.perturbed(m2_decenter_x=3e-5)
    measured = Sensor().measure(layout)
    truth = layout.summary()["main"]["zernike"]
    assert measured.nulled((8,))[0] == pytest.approx(truth["8"], rel=0.15)
    assert measured.nulled((2,))[0] == pytest.approx(truth["2"], rel=0.15)


def test_sigma_of_each_distribution():
    assert sigma(Tolerance("m2_despace", 50e-6, "normal", 2.0)) == pytest.approx(25e-6)
    assert sigma(Tolerance("m2_tilt_x", 20.0, "uniform")) == pytest.approx(20 / math.sqrt(3))


def test_example_realigns_within_twice_the_sensor_error(tmp_path):
    """The issue's acceptance: seeded M2 misalignments up to the tolerance study's 3 sigma
    (trial 0 at +3 sigma on every toleranced motion) end, after the loop, with a traced
    residual within twice the sensor's own error; design.toml reads back as the realigned
    layout."""
    # As tiwfs optimize passes it: the parsed document.
    outcome = run_study(TomlDocument.read(EXAMPLE), EXAMPLE, tmp_path, compare="scipy",
                        progress=False)  # fmt: skip
    assert len(outcome.constraints) == 4
    assert all(c["satisfied"] for c in outcome.constraints.values()), outcome.constraints
    sensor_error = outcome.extra["sensor_error"]
    assert 1e-9 < sensor_error < 10e-9
    first = outcome.extra["trials"][0]
    assert first["residual_before"] > 50 * sensor_error  # a real misalignment
    realigned = load_design(tmp_path / "design.toml")
    traced = realigned.summary()["main"]["rms_wfe_tilt_removed"]
    assert traced == pytest.approx(outcome.objective_final, rel=1e-6)
    assert (tmp_path / "report.html").is_file()
    assert outcome.scipy["objective_final"] >= outcome.extra["first_pass_misfit"] * (1 - 1e-6)


def _study(tmp_path, old: str, new: str) -> Path:
    text = EXAMPLE.read_text()
    assert old in text
    text = text.replace(old, new).replace("../../configurations", str(ROOT / "configurations"))
    text = text.replace(
        '"fizeau_tolerances.toml"', f'"{EXAMPLE.parent / "fizeau_tolerances.toml"}"'
    )
    path = tmp_path / "study.toml"
    path.write_text(text)
    return path


#: Each error message and the edit of the example that provokes it.
BAD_INPUTS = {
    "motions.m1_radius_error = '1 mm': not an M2 motion": (
        'm2_despace = "75 um"', 'm2_despace = "75 um"\nm1_radius_error = "1 mm"'),
    "a scale must be > 0": ('m2_despace = "75 um"', 'm2_despace = "0 um"'),
    "the toleranced ['m2_decenter_x'] must be commanded": ('m2_decenter_x = "30 um"\n', ""),
    "passes = 0: must be >= 1": ("passes = 2", "passes = 0"),
    "expected one of 'plain', 'deconvolve'": ('method = "plain"', 'method = "phase-shift"'),
    "sigma = 3.0: unknown key": ("sigmas = 3.0", "sigma = 3.0"),
}  # fmt: skip


@pytest.mark.parametrize("message", list(BAD_INPUTS))
def test_bad_inputs_name_the_key_and_line(tmp_path, message):
    path = _study(tmp_path, *BAD_INPUTS[message])
    with pytest.raises(InputError, match="line") as error:
        load_realign_study(tomllib.loads(path.read_text()), path)
    assert message in str(error.value)


def test_a_perturbed_design_is_refused(tmp_path):
    design = tmp_path / "design.toml"
    design.write_text(DESIGN.read_text() + '\n[perturbation]\nm2_despace = "10 um"\n')
    path = _study(tmp_path, "seed = 1", "seed = 1")
    path.write_text(path.read_text().replace(str(DESIGN), str(design)))
    with pytest.raises(InputError, match="starts from an aligned design"):
        load_realign_study(tomllib.loads(path.read_text()), path)
