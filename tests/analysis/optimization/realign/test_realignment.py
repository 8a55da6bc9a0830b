"""Problem 3 of issue 12: realigning M2 from the sensor's measurement.

The truths: the numpy ray trace of the perturbed layout (its Zernike terms, by finite
differences for the Jacobian), the traced residual after the loop, and the example tolerance
study's own criterion (the sensor's error on the nominal design).
"""

from __future__ import annotations

import json
import math
import tomllib
from pathlib import Path

import casadi
import numpy as np
import pytest

from tiwfs.analysis.cli import main
from tiwfs.analysis.optimization.realign.measurement import NULLED, Sensor, autofocus
from tiwfs.analysis.optimization.realign.run import run_study
from tiwfs.analysis.optimization.realign.solve import Realigner
from tiwfs.analysis.optimization.realign.study import load_realign_study, sigma
from tiwfs.analysis.tolerancing.analyses import Tolerance
from tiwfs.configurations.compensators import refocus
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
    """casadi's exact Jacobian of the nulled terms in the motions and the detector offset
    against central differences of the numpy trace of the perturbed layout, at a misaligned
    point (steps of 1e-3 of each scale; 10 um of detector)."""
    names = (*realigner.names, "focus")
    p = casadi.MX.sym("p", len(names))
    jacobian = casadi.Function("j", [p], [casadi.jacobian(realigner.terms(p), p)])
    at = np.array([1e-5, -5e-6, 20 * ARCSEC, -10 * ARCSEC, 3e-5, 2e-4])
    exact = np.array(jacobian(at))
    for k, name in enumerate(names):
        h = 1e-3 * SCALES.get(name, 1e-2)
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
    assert np.all(np.abs(estimate) <= 4 * realigner.scales * (1 + 1e-9))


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
    # IPOPT's first pass is at least as good as SLSQP's solve of the same problem, up to the
    # change IPOPT stops at (Realigner.estimate: two iterations changing the misfit by less
    # than a tenth of the noise floor, squared, in nm^2; 6e-4 nm^2 here, where the two
    # differed by 2e-5).
    stop = (0.1 * outcome.extra["noise_floor"] * 1e9) ** 2
    assert outcome.scipy["objective_final"] >= outcome.extra["first_pass_misfit"] - stop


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


def test_autofocus_from_frames_lands_where_the_rays_focus(nominal):
    """The frame-only autofocus (sharpest frame) against the ray-traced refocus (the main
    arm's traced defocus nulled): a 750 um despace (10x the shipped scale) moves the focus by
    about 24 mm; the two agree to 0.5 mm (what leaves the retrieval well within range)."""
    layout = nominal.perturbed(m2_despace=7.5e-4, m2_decenter_x=1e-4)
    traced = refocus(layout).dof("focus")
    assert abs(traced) > 0.01
    found = autofocus(Sensor(), layout, 0.05)
    assert found == pytest.approx(traced, abs=5e-4)


def test_the_reading_takes_out_the_detectors_known_defocus(nominal, realigner):
    """Terms measured with the detector moved 1 mm (180 nm of defocus), the model's detector
    defocus taken out, equal those measured with the detector at its design position to 10 %
    of the defocus the move made (the retrieval's gain on a large defocus is not 1: the next
    pass reads what is left)."""
    layout = nominal.perturbed(m2_despace=3e-5, m2_decenter_y=2e-5)
    at_home = Sensor().measure(layout).nulled(realigner.nulled)
    moved = Sensor().measure(layout.perturbed(focus=1e-3)).nulled(realigner.nulled)
    made = moved[0] - at_home[0]
    assert abs(made) > 100e-9  # the offset makes a real defocus
    np.testing.assert_allclose(realigner.reading(moved, 1e-3), at_home, atol=0.1 * abs(made))


def test_the_null_space_is_what_the_traced_terms_do_not_see(nominal, realigner):
    """Moving M2 along each reported combination (one scale) changes the numpy-traced focus
    and coma by less than 1 % of what the same size of motion along any single axis does;
    on axis it is the coma-free pivot, decenter with the opposite tilt."""
    null = realigner.null_space()
    assert null.shape == (2, len(realigner.names))
    base = numpy_terms(nominal)
    single = min(
        np.linalg.norm(numpy_terms(nominal.perturbed(**{name: s})) - base)
        for name, s in zip(realigner.names, realigner.scales, strict=True)
        if name != "m2_despace"
    )
    for vector in null:
        motion = dict(zip(realigner.names, vector * realigner.scales, strict=True))
        assert np.linalg.norm(numpy_terms(nominal.perturbed(**motion)) - base) < 0.01 * single
        assert abs(vector[realigner.names.index("m2_despace")]) < 1e-3
    # Each combination pairs one decenter with the tilt about the other axis, nothing else.
    names = realigner.names
    for decenter, tilt in (("m2_decenter_y", "m2_tilt_x"), ("m2_decenter_x", "m2_tilt_y")):
        (vector,) = [v for v in null if abs(v[names.index(decenter)]) > 0.5]
        others = [abs(v) for n, v in zip(names, vector, strict=True) if n not in (decenter, tilt)]
        assert max(others) < 1e-9 and abs(vector[names.index(tilt)]) > 0.1
        assert realigner.describe(vector).startswith(f"{decenter} +1 um with {tilt}")


def _scaled_study(tmp_path: Path, factor: float, seed: int, trials: int, passes: int) -> Path:
    """The shipped realign study with the shipped tolerance study's M2 tolerances scaled by
    ``factor`` (the [motions] scales with them), another seed, trial count and pass limit."""
    tolerances = (EXAMPLE.parent / "fizeau_tolerances.toml").read_text()
    for name, value, unit in (("m2_decenter_x", 20, "um"), ("m2_decenter_y", 20, "um"),
                              ("m2_tilt_x", 20, "arcsec"), ("m2_despace", 50, "um")):  # fmt: skip
        old = f'name = "{name}"\nvalue = "{value} {unit}"'
        assert old in tolerances
        tolerances = tolerances.replace(
            old, f'name = "{name}"\nvalue = "{value * factor:g} {unit}"'
        )
    tolerances = tolerances.replace("../../configurations", str(ROOT / "configurations"))
    (tmp_path / "tolerances.toml").write_text(tolerances)
    study = _study(tmp_path, "seed = 1", f"seed = {seed}").read_text()
    study = study.replace(f'"{EXAMPLE.parent / "fizeau_tolerances.toml"}"', '"tolerances.toml"')
    study = study.replace("trials = 4", f"trials = {trials}").replace(
        "passes = 2", f"passes = {passes}"
    )
    study = study[: study.index("[motions]")]  # the scales: the scaled tolerances at 3 sigma
    path = tmp_path / "study.toml"
    path.write_text(study)
    return path


@pytest.mark.parametrize(("factor", "seed"), [(5, 11), (10, 23)])
def test_ten_times_the_shipped_misalignment_is_captured_and_exits_zero(tmp_path, factor, seed):
    """The issue's acceptance: the shipped M2 tolerances scaled 5x and 10x (trial 0 at +3
    sigma of each, others drawn), 8 passes at most: ``tiwfs optimize`` exits 0, every trial
    ends within twice the sensor's own error (the truth: the traced residual) and converged
    (its reading at the noise floor) before the pass limit; no pass ran to an iteration
    limit; the report names the unseen decenter/tilt combination."""
    path = _scaled_study(tmp_path, factor, seed, trials=3, passes=8)
    assert main(["optimize", str(path), "--out", str(tmp_path / "out")]) == 0
    results = json.loads((tmp_path / "out" / "results.json").read_text())
    bound = 2 * results["sensor_error"]
    assert results["solver_status"] == "solved: every trial converged to the sensor's noise floor"
    first = results["trials"][0]
    assert first["residual_before"] > 100 * bound  # a misalignment far beyond the bound
    for trial in results["trials"]:
        assert trial["converged"] and len(trial["passes"]) <= 8
        assert trial["passes"][-1]["residual"] <= bound
        assert not any("iteration limit" in p["solver_status"] for p in trial["passes"])
    assert any("m2_decenter_y" in e["in_words"] for e in results["null_space"])
    assert "cannot see" in (tmp_path / "out" / "report.html").read_text()


def test_a_trial_left_above_the_bound_exits_non_zero(tmp_path, capsys):
    """One pass at 10x the shipped misalignment cannot reach the bound: the command says so
    and exits 1; results.json records which solver ran the passes (IPOPT, its exact
    Hessian: the realignment's objective is not given as residuals)."""
    path = _scaled_study(tmp_path, 10, 5, trials=1, passes=1)
    assert main(["optimize", str(path), "--out", str(tmp_path / "out")]) == 1
    assert "not realigned: trial(s) 0 above the bound after 1 passes" in capsys.readouterr().out
    solver = json.loads((tmp_path / "out" / "results.json").read_text())["solver"]
    assert (solver["method"], solver["name"], solver["hessian"]) == ("ipopt", "IPOPT", "exact")


def test_the_truth_panel_shows_the_residual_over_the_region_its_bound_is_judged_on(nominal):
    """The traced residual is judged on the full disk (the layout summary's RMS): the truth
    map covers that disk, central obscuration included, and its title gives that RMS, in
    plain figures, beside the bound."""
    from types import SimpleNamespace

    from tiwfs.analysis.optimization.realign.measurement import residual_wfe
    from tiwfs.analysis.optimization.realign.report import maps_figure
    from tiwfs.analysis.optimization.solver.report import nm_text

    layout = nominal.perturbed(m2_decenter_x=20e-6, m2_tilt_y=10 * ARCSEC)
    residual = residual_wfe(layout)
    axis = np.linspace(-0.25, 0.25, 32)
    retrieval = SimpleNamespace(x=axis, y=axis, mask=np.ones((32, 32), bool),
                                wfe=np.outer(axis, axis) * 1e-6)  # fmt: skip
    step = SimpleNamespace(measurement=SimpleNamespace(retrieval=retrieval), layout=layout,
                           residual=residual)  # fmt: skip
    figure = maps_figure({"steps": [step, step]}, sensor_error=500e-9)
    truth = figure.axes[2]  # the three panels, then their colour bars
    title = truth.get_title()
    assert f"RMS {nm_text(residual * 1e9)} over the full disk" in title
    assert "bound 1000 nm, on the full disk" in title and "e+" not in title
    drawn = np.asarray(truth.images[0].get_array().filled(np.nan))
    n = drawn.shape[0]
    assert np.isfinite(drawn[n // 2, n // 2])  # the obscured centre is part of the disk
    assert np.sqrt(np.nanmean(drawn**2)) == pytest.approx(residual * 1e9, rel=0.05)
