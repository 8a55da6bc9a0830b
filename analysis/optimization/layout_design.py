"""Design studies whose variables are a layout's degrees of freedom (``arm = "main"`` or
``"reference"``).

:func:`run_layout_study` binds the study's degrees of freedom to the arm
(:func:`~tiwfs.analysis.optimization.models.layout_arm`, over the study's wavelengths and
field points), builds the same problem as the reference-lens studies
(:func:`~tiwfs.analysis.optimization.design.problem_on`), solves it with IPOPT, re-traces the
optimum with the numpy engine, optionally solves it with scipy, and writes ``design.toml``
(the design with the optimum as its ``[perturbation]``: ``tiwfs layout``, ``simulate``,
``tolerance`` and ``trade`` read it as is) and ``report.html`` (before/after OPD maps).
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import replace
from pathlib import Path

import numpy as np

from tiwfs.analysis.optimization.design import (
    Progress,
    numeric_functions,
    problem_on,
    refuse_failing_chief_rays,
    retrace,
    solve_ipopt,
    variable_values,
)
from tiwfs.analysis.optimization.models import ArmModel, layout_arm
from tiwfs.analysis.optimization.outcome import OptimizationOutcome
from tiwfs.analysis.optimization.problem import DesignProblem
from tiwfs.analysis.optimization.quantities import NotAnExpression
from tiwfs.analysis.optimization.report import opd_rows, write_outcome_report
from tiwfs.analysis.optimization.study import DesignStudy
from tiwfs.analysis.reporting.canvas import agg_figure
from tiwfs.analysis.reporting.report import Figure, Section
from tiwfs.configurations.design_file import load_design
from tiwfs.optics.io.atomic_files import write_text_atomically
from tiwfs.optics.io.toml_input import SHORTEST, InputError
from tiwfs.optics.pupil import zernike
from tiwfs.optics.raytrace.paraxial import first_order
from tiwfs.optics.raytrace.wavefront import pupil_map

#: Field points shown in the report's maps (the first ones of the study).
SHOWN_FIELDS = 3


def layout_model(spec: DesignStudy, layout) -> ArmModel:
    """The study's arm of ``layout`` with its degrees of freedom as variables."""
    try:
        model = layout_arm(
            layout,
            spec.arm,
            [v.name for v in spec.variables],
            n=spec.grid,
            wavelengths=spec.wavelengths,
            fields=spec.fields,
        )
    except ValueError as error:
        raise InputError(f"{spec.source}: [variables]: {error}") from None
    refuse_failing_chief_rays(spec, model)
    return model


def layout_problem(spec: DesignStudy, model: ArmModel, focal: float | None) -> DesignProblem:
    """The study's problem on ``model``; a quantity that can't be an expression of the
    variables (a degree of freedom moving the other arm non-affinely, ``C_A`` through the
    fibre coupling) is an :class:`InputError` naming it."""
    try:
        return problem_on(spec, model, focal)
    except NotAnExpression as error:
        raise InputError(f"{spec.source}: [variables]: {error}") from None


def solve_model(
    spec: DesignStudy,
    model: ArmModel,
    focal: float | None,
    *,
    compare: str | None = None,
    progress: Progress | None = None,
) -> tuple[OptimizationOutcome, np.ndarray, np.ndarray]:
    """Solve the study's problem on one arm with IPOPT, re-trace the optimum with the numpy
    engine and, with ``compare="scipy"``, solve it again with scipy.

    Returns
    -------
    outcome : OptimizationOutcome
        With ``objective_retraced_numpy`` and ``retrace_relative_difference`` in ``extra``.
    initial, final : ndarray
        The start and the optimum (SI, the variables' order).
    """
    outcome = solve_ipopt(spec, layout_problem(spec, model, focal), progress)
    extra = {
        "arm": spec.arm,
        "fields_rad": [list(f) for f in spec.fields],
        **retrace(spec, model, outcome),
    }
    scipy = None
    if compare == "scipy":
        # A fresh problem: IPOPT's Opti instance is not reused.
        scipy = layout_problem(spec, model, focal).solve_scipy(
            max_iterations=spec.max_iterations, numeric=numeric_functions(spec, model)
        )
        scipy["speed_ratio"] = scipy["seconds"] / outcome.seconds
    outcome = replace(outcome, scipy=scipy, extra={**outcome.extra, **extra})
    return outcome, variable_values(outcome, "initial"), variable_values(outcome)


def perturbation_text(
    layout, values: Mapping[str, float], comment: str = "The optimised state (tiwfs optimize)."
) -> str:
    """The ``[perturbation]`` table of ``values`` (SI), each written in its own unit, under
    the line ``# comment``: appended to a design file's text, ``tiwfs layout`` reads it."""
    entries = []
    for name, value in values.items():
        # The design reader refuses a non-zero length under SHORTEST (1e-12 m): what a solve
        # leaves below it is the zero it converged to.
        value = 0.0 if abs(value) < SHORTEST else value
        unit = layout.degrees_of_freedom[name].unit.to_string()
        entries.append(f'{name} = "{value:.12g} {unit}"' if unit else f"{name} = {value:.12g}")
    return f"\n# {comment}\n[perturbation]\n" + "\n".join(entries) + "\n"


def run_layout_study(
    spec: DesignStudy,
    out: Path,
    *,
    compare: str | None = None,
    progress: Progress | None = None,
) -> OptimizationOutcome:
    """Solve a degree-of-freedom study; write ``out/design.toml`` and ``out/report.html``.

    Raises
    ------
    InputError
        If the design already carries a ``[perturbation]`` (the variables add to the design
        as given, and the optimised design is written as one), or a variable cannot be bound
        (it moves the arm's surfaces non-affinely, or a reference-arm variable moves the main
        arm).
    """
    layout = load_design(spec.design_path)
    if layout.perturbation:
        raise InputError(
            f"{spec.source}: design: {spec.design_path.name} has a [perturbation]; give the "
            "study's start as {bounds = [...], start = ...} in [variables] instead"
        )
    model = layout_model(spec, layout)
    focal = float(first_order(layout.arms.main, layout.wavelength).efl)
    outcome, initial, final = solve_model(spec, model, focal, compare=compare, progress=progress)
    out.mkdir(parents=True, exist_ok=True)
    values = {v.name: float(x) for v, x in zip(spec.variables, final, strict=True)}
    write_text_atomically(
        out / "design.toml",
        spec.design_text.rstrip("\n") + "\n" + perturbation_text(layout, values),
    )
    write_maps_report(
        out, spec, outcome, model, [initial, final],
        title="Layout design optimisation",
        summary=f"{len(spec.variables)} degrees of freedom of the {spec.arm} arm varied "
        + solve_summary(spec, outcome),
        maps_title=f"The {spec.arm} arm's OPD before and after",
        start="the start",
    )  # fmt: skip
    return outcome


def solve_summary(spec: DesignStudy, outcome: OptimizationOutcome) -> str:
    """The report summary's account of the solve, after what was varied: the objective, the
    wavelengths and field points it covers, start -> optimum and the numpy re-trace."""
    return (
        f"to minimise {spec.objective.name} over {len(spec.wavelengths)} wavelength(s) and "
        f"{len(spec.fields)} field point(s): {outcome.objective_initial:.6g} -> "
        f"{outcome.objective_final:.6g} {spec.objective.unit}; numpy re-trace of the optimum "
        f"{outcome.extra['objective_retraced_numpy']:.6g}."
    )


def write_maps_report(
    out: Path,
    spec: DesignStudy,
    outcome: OptimizationOutcome,
    model: ArmModel,
    points: list[np.ndarray],
    *,
    title: str,
    summary: str,
    maps_title: str,
    start: str,
) -> None:
    """``out/report.html`` of a layout or prescription study: the outcome, then one section
    of OPD maps at ``points`` (:func:`maps_figure`; ``start`` names the first row)."""
    maps = Figure(maps_title, maps_figure(model, points, spec), maps_caption(spec, start))
    write_outcome_report(
        out, title, summary, outcome, [Section("Maps", "", [], [maps])],
        spec.text, spec.source, spec.seed,
    )  # fmt: skip


def field_labels(fields) -> list[str]:
    """Field points (radians) in one unit for a whole figure: arcseconds, or degrees once
    any reaches 0.1 degree."""
    degrees = np.degrees(np.asarray(fields, dtype=float))
    if np.abs(degrees).max() >= 0.1:
        return [f"({x:.2f} deg, {y:.2f} deg)" for x, y in degrees]
    return [f'({x * 3600:.0f}", {y * 3600:.0f}")' for x, y in degrees]


def shown_modes(spec: DesignStudy) -> tuple[int, ...]:
    """Noll modes fitted out of the maps: those the objective removes (an ``rms_wfe``
    objective), piston otherwise, so the maps show what the objective saw."""
    if spec.objective.name == "rms_wfe":
        return tuple(sorted({1, *spec.objective.removed}))
    return (1,)


def without_modes(pupil, modes: tuple[int, ...]) -> np.ndarray:
    """The map's OPD (metres) with the least-squares fit of Noll ``modes`` removed."""
    coefficients = zernike.fit(pupil.opd, pupil.mask, pupil.x, pupil.y, pupil.radius, modes)
    basis = zernike.zernike_basis(modes, pupil.x, pupil.y, pupil.radius)
    return pupil.opd - np.tensordot(coefficients, basis, axes=1)


def maps_figure(model: ArmModel, points: list[np.ndarray], spec: DesignStudy):
    """OPD maps of the arm at each of ``points`` (rows) and the first field points (columns),
    the objective's removed modes fitted out (:func:`shown_modes`)."""
    fields = spec.fields[:SHOWN_FIELDS]
    modes = shown_modes(spec)
    figure = agg_figure(figsize=(3.4 * len(fields) + 1.2, 6.2), layout="constrained")
    rows = []
    for row, p in enumerate(points):
        system = model.numeric(p)
        pupils = [pupil_map(system, 64, field=f, wavelength=spec.wavelengths[0]) for f in fields]
        state = "start" if row == 0 else "optimum"
        maps = []
        for pupil, label in zip(pupils, field_labels(fields), strict=True):
            opd = without_modes(pupil, modes) * 1e9
            rms = float(np.sqrt(np.mean(opd[pupil.mask] ** 2)))
            maps.append((opd, pupil.mask, f"{state}, field {label}\nRMS {rms:.3g} nm"))
        rows.append(maps)
    opd_rows(figure, rows)
    return figure


def maps_caption(spec: DesignStudy, start: str) -> str:
    """The maps figure's caption: rows, columns and the modes fitted out."""
    names = {1: "piston", 2: "tilt x", 3: "tilt y", 4: "focus"}
    removed = ", ".join(names.get(j, f"Z{j}") for j in shown_modes(spec))
    return (
        f"Top row: {start}; bottom row: the optimum; columns: the study's first field points "
        f"at its first wavelength. OPD in nm with {removed} fitted out (what the objective "
        "sees), on each row's own colour scale."
    )
