"""Design studies whose source is a ``tiwfs trace`` prescription (``prescription = "..."``).

:func:`run_prescription_study` reads the prescription, binds the study's ``surface.K.FIELD``
variables to its elements (:func:`~tiwfs.analysis.optimization.solver.models.prescription_arm`,
over the study's wavelengths and field points; a ``"paraxial focus"`` solve re-solved at
every iterate), solves the problem the other design studies solve
(:func:`~tiwfs.analysis.optimization.design.solve.solve_model`: IPOPT, the numpy re-trace,
the optional scipy run), and writes ``prescription.toml`` (the optimised system, by
:func:`~tiwfs.optics.raytrace.prescription_export.write_prescription`: ``tiwfs trace`` reads
it as is) and ``report.html`` (before/after OPD maps).
"""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

from tiwfs.analysis.optimization.design.report import write_maps_report
from tiwfs.analysis.optimization.design.solve import (
    Progress,
    refuse_failing_chief_rays,
    solve_model,
    solve_summary,
)
from tiwfs.analysis.optimization.design.study import DesignStudy
from tiwfs.analysis.optimization.solver.models import ArmModel, prescription_arm
from tiwfs.analysis.optimization.solver.outcome import OptimizationOutcome
from tiwfs.optics.io.atomic_files import write_text_atomically
from tiwfs.optics.raytrace.prescription import load_prescription
from tiwfs.optics.raytrace.prescription_export import format_prescription

#: The optimised system's file in the output folder.
PRESCRIPTION_FILE = "prescription.toml"


def prescription_model(spec: DesignStudy) -> ArmModel:
    """The study's prescription with its ``surface.K.FIELD`` variables (element ``K - 1``)."""
    system = load_prescription(spec.design_path)
    variables = {v.name: (v.surface - 1, v.field) for v in spec.variables}
    model = prescription_arm(
        system,
        variables,
        n=spec.grid,
        wavelengths=spec.wavelengths,
        fields=spec.fields,
        refocus=spec.refocus,
    )
    refuse_failing_chief_rays(spec, model)
    return model


def run_prescription_study(
    spec: DesignStudy,
    out: Path,
    *,
    compare: str | None = None,
    progress: Progress | None = None,
) -> OptimizationOutcome:
    """Solve a prescription study; write ``out/prescription.toml`` and ``out/report.html``."""
    model = prescription_model(spec)
    outcome, initial, final = solve_model(spec, model, None, compare=compare, progress=progress)
    out.mkdir(parents=True, exist_ok=True)
    # Written at the prescription's own wavelengths and fields (the study may sample others):
    # the system's numbers are the optimum's, to 17 digits.
    write_text_atomically(out / PRESCRIPTION_FILE, format_prescription(model.numeric(final)))
    outcome = replace(outcome, extra={**outcome.extra, "prescription": PRESCRIPTION_FILE})
    write_maps_report(
        out, spec, outcome, model, [initial, final],
        title=f"Prescription optimisation: {spec.design_path.name}",
        summary=_summary(spec, outcome),
        maps_title="OPD before and after",
        start="the prescription as given",
    )  # fmt: skip
    return outcome


def _summary(spec: DesignStudy, outcome: OptimizationOutcome) -> str:
    """The report's one-paragraph summary."""
    solve = " (the paraxial-focus solve re-solved at every iterate)" if spec.refocus else ""
    return (
        f"{len(spec.variables)} surface field(s) of {spec.design_path.name} varied{solve} "
        f"{solve_summary(spec, outcome)} The optimised system is {PRESCRIPTION_FILE}, for "
        "tiwfs trace."
    )
