"""Design studies whose source is a ``tiwfs trace`` prescription (``prescription = ...``):
the shipped best-form singlet, the written prescription re-traced, and bad inputs."""

from __future__ import annotations

from functools import partial
from pathlib import Path

import numpy as np
import pytest
from study_runs import run_study, write_study

from tiwfs.analysis.cli import main
from tiwfs.analysis.optimization.solver.models import prescription_arm
from tiwfs.analysis.optimization.solver.quantities import Quantity
from tiwfs.optics.raytrace.files.prescription import load_prescription
from tiwfs.optics.raytrace.materials import glass
from tiwfs.optics.raytrace.paraxial import first_order

ROOT = Path(__file__).resolve().parents[4]
STUDY = (ROOT / "analysis/examples/optimize_singlet.toml").read_text()
SINGLET = ROOT / "optics/raytrace/examples/singlet.toml"
#: The study on axis at the d line alone: what the bending changes is spherical aberration.
ON_AXIS = STUDY.replace("seed = 0", 'seed = 0\nwavelengths = ["587.6 nm"]\nfields = [[0, 0]]')


RELATIVE = "../../optics/raytrace/examples/singlet.toml"
study_file = partial(write_study, relative=RELATIVE, source=SINGLET)
run = partial(run_study, relative=RELATIVE, source=SINGLET)


def finals(results: dict) -> tuple[float, float]:
    v = results["variables"]
    return v["surface.1.curvature"]["final"], v["surface.2.curvature"]["final"]


def test_the_written_prescription_retraced_gives_the_reported_objective(tmp_path):
    results = run(tmp_path, STUDY)
    assert results["solver_status"] == "solved"
    assert results["objective_final"] < 0.9 * results["objective_initial"]
    written = load_prescription(tmp_path / "out" / "prescription.toml")
    # The file carries numbers only: the focus solve's result, to 17 digits.
    singlet = load_prescription(SINGLET)
    model = prescription_arm(
        written, {}, n=16, wavelengths=singlet.wavelengths, fields=singlet.field_angles
    )
    retraced = Quantity("rms_wfe", removed=(1, 4)).value(model, [])
    assert retraced == pytest.approx(results["objective_final"], rel=1e-9)
    # The EFL constraint holds in the written file, and the back distance is at paraxial focus.
    data = first_order(written)
    assert data.efl == pytest.approx(0.1, rel=1e-6)
    assert written.surfaces[1].thickness == pytest.approx(data.bfl, rel=1e-12)
    assert results["constraints"]["efl"]["satisfied"]


def test_the_efl_is_the_thick_lens_lensmaker_formula(tmp_path):
    c1, c2 = finals(run(tmp_path, STUDY))
    n, d = glass("N-BK7").index(587.6e-9), 5e-3
    power = (n - 1) * (c1 - c2) + (n - 1) ** 2 * d * c1 * c2 / n
    assert 1 / power == pytest.approx(0.1, rel=1e-6)


def test_the_on_axis_optimum_is_near_the_third_order_best_form(tmp_path):
    c1, c2 = finals(run(tmp_path, ON_AXIS))
    n = glass("N-BK7").index(587.6e-9)
    best_form = 2 * (n**2 - 1) / (n + 2)  # 0.7397: minimum third-order spherical aberration
    shape = (c1 + c2) / (c1 - c2)
    # Measured 0.710: the 5 mm thickness and the higher orders at f/5 move it by -4 %.
    assert shape == pytest.approx(best_form, abs=0.04)
    assert shape < 1.0  # bent away from the plano-convex start


BAD_INPUT = [
    ('prescription = "', 'design = "x.toml"\nprescription = "', "not both"),
    ('prescription = "../../optics/raytrace/examples/singlet.toml"\n', "", "missing required key"),
    ('"surface.2.curvature"', '"surface.7.curvature"', "unknown surface: the prescription has"),
    ('"surface.2.curvature"', '"surface.2.colour"', "surface.K.FIELD"),
    ('"surface.2.curvature" = ["-20 1/m", "10 1/m"]', '"surface.2.thickness" = ["80 mm", "120 mm"]',
     "paraxial focus"),
    ('quantity = "efl"', 'quantity = "opd_between_arms"', "needs both arms of a layout"),
    ('equal = "100 mm"', 'equal = "telescope"', "a prescription has no telescope"),
    ('kind = "design"', 'kind = "design"\narm = "main"', "give no arm"),
]  # fmt: skip


@pytest.mark.parametrize(("old", "new", "message"), BAD_INPUT)
def test_bad_prescription_study_input_names_file_key_and_line(tmp_path, capsys, old, new, message):
    assert old in STUDY
    path = study_file(tmp_path, STUDY.replace(old, new))
    assert main(["optimize", str(path), "--out", str(tmp_path / "out")]) == 2
    error = capsys.readouterr().err
    assert message in error and str(path) in error
    assert error.count("\n") == 1 and "Traceback" not in error
    if "missing" not in message:
        assert ", line " in error


def test_the_example_is_shipped_by_tiwfs_examples():
    from tiwfs.analysis.cli.examples import shipped_examples

    assert "analysis/examples/optimize_singlet.toml" in shipped_examples()


def test_wavelengths_and_fields_default_to_the_prescriptions(tmp_path):
    from tiwfs.analysis.optimization.design.study import parse_design_study
    from tiwfs.optics.io.toml_input import TomlDocument

    path = study_file(tmp_path, STUDY)
    spec = parse_design_study(TomlDocument.read(path), path)
    singlet = load_prescription(SINGLET)
    assert spec.wavelengths == singlet.wavelengths and spec.fields == singlet.field_angles
    assert spec.refocus and np.isclose(spec.constraints[0].quantity.wavelength, 587.6e-9)


def test_the_maps_state_their_wavelength_in_every_panel_title(tmp_path):
    """The singlet's maps are at the prescription's first wavelength (d line): each panel
    says so."""
    from tiwfs.analysis.optimization.design.prescription import prescription_model
    from tiwfs.analysis.optimization.design.report import maps_figure
    from tiwfs.analysis.optimization.design.study import parse_design_study
    from tiwfs.optics.io.toml_input import TomlDocument

    path = study_file(tmp_path, STUDY)
    spec = parse_design_study(TomlDocument.read(path), path)
    model = prescription_model(spec)
    figure = maps_figure(model, [model.initial, model.initial], spec)
    titles = [axes.get_title() for axes in figure.axes if axes.images]
    first = load_prescription(SINGLET).wavelengths[0]
    assert len(titles) == 6
    assert all(f"{first * 1e9:.1f} nm" in title for title in titles), titles
