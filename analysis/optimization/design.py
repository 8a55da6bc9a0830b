"""``tiwfs optimize`` for studies of kind ``"design"``: problem 1, the achromatic reference lens.

:func:`run_study` reads the study (:mod:`~tiwfs.analysis.optimization.study`), builds one
problem per glass pair (an outer loop; each starts from its first-order achromat,
:func:`~tiwfs.analysis.optimization.achromat.predesign`), solves each with IPOPT, keeps the
best feasible one, re-traces it with the numpy engine, optionally solves the same problem
with scipy (``compare="scipy"``: SLSQP with finite differences of the numpy engine, the way
one would optimise without this layer), and writes ``design.toml`` (the intermediate design
with the optimised lens as ``[[telephoto.surface]]`` tables) and ``report.html``.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np

from tiwfs.analysis.optimization import achromat
from tiwfs.analysis.optimization.models import ArmModel, prescription_arm
from tiwfs.analysis.optimization.outcome import OptimizationOutcome
from tiwfs.analysis.optimization.problem import DesignProblem, Variable
from tiwfs.analysis.optimization.report import opd_rows, write_outcome_report
from tiwfs.analysis.optimization.study import (
    HESSIANS,
    LAYOUT_ARMS,
    PRESCRIPTION,
    DesignStudy,
    parse_design_study,
)
from tiwfs.analysis.reporting.canvas import agg_figure
from tiwfs.analysis.reporting.report import Figure, Section, Table
from tiwfs.configurations.design_file import load_design
from tiwfs.configurations.intermediate import IntermediateLayout
from tiwfs.optics.io.toml_input import InputError
from tiwfs.optics.raytrace.paraxial import first_order
from tiwfs.optics.raytrace.wavefront import pupil_map, reference_sphere

Progress = Callable[[int, float, float], None]


def build(
    study: DesignStudy, layout: IntermediateLayout, surfaces, focal_length: float
) -> tuple[ArmModel, DesignProblem]:
    """The lens model of ``surfaces`` and the study's problem on it (a fresh problem per
    solve, :func:`problem_on` on the same model: IPOPT and scipy each get their own)."""
    model = _model(study, surfaces, layout.reference_radius, layout.wavelength)
    refuse_failing_chief_rays(study, model)
    return model, problem_on(study, model, focal_length)


def refuse_failing_chief_rays(study: DesignStudy, model: ArmModel) -> None:
    """Trace each field point's chief ray at the study's start with the numpy engine.

    The symbolic ray carries no failure flag (a ray that misses a surface still gives numbers),
    so a field the system cannot image would be optimised on meaningless values: refuse it
    before the solve, naming the study's ``fields`` entry and the wavelength.

    Raises
    ------
    InputError
        If a chief ray misses a surface or is totally reflected.
    """
    start = [
        float(initial) if spec.start is None else spec.start
        for spec, initial in zip(study.variables, model.initial, strict=True)
    ]
    system = model.numeric(start)
    for index, field in enumerate(study.fields):
        for wavelength in study.wavelengths:
            try:
                reference_sphere(system, field, wavelength)
            except ValueError as error:
                degrees = ", ".join(f"{math.degrees(a):.6g} deg" for a in field)
                raise InputError(
                    f"{study.source}: fields[{index}] = [{degrees}] at "
                    f"{wavelength * 1e9:.6g} nm: {error}"
                ) from None


def _model(study: DesignStudy, surfaces, radius: float, wavelength: float) -> ArmModel:
    """The lens alone with the study's variables (``lens.K.FIELD`` -> element ``K - 1``)."""
    system = achromat.lens_system(surfaces, radius, wavelength)
    for spec in study.variables:
        if spec.surface > len(surfaces):
            raise InputError(
                f"{study.source}: variable {spec.name}: the lens has {len(surfaces)} surfaces"
            )
    variables = {spec.name: (spec.surface - 1, spec.field) for spec in study.variables}
    return prescription_arm(
        system, variables, n=study.grid, wavelengths=study.wavelengths, fields=study.fields
    )


def problem_on(study: DesignStudy, model: ArmModel, focal_length: float | None) -> DesignProblem:
    """Variables, objective and constraints of the study on ``model`` (``focal_length``: the
    telescope's EFL, for ``equal = "telescope"``; None where the study has no telescope)."""
    variables = []
    for spec, initial in zip(study.variables, model.initial, strict=True):
        initial = initial if spec.start is None else spec.start
        clipped = min(max(float(initial), spec.lower), spec.upper)
        variables.append(Variable(spec.name, clipped, spec.lower, spec.upper, spec.unit))
    problem = DesignProblem(variables)
    p = problem.p
    if study.objective.name == "rms_wfe":
        problem.minimize_rms(
            study.objective.residuals(model, p),
            "rms_wfe",
            "m",
            jacobian=model.residual_jacobian(p, study.objective.removed),
        )
    else:
        problem.minimize(
            study.objective.expression(model, p), study.objective.name, study.objective.unit
        )
    for c in study.constraints:
        bound = focal_length if c.bound is None else c.bound
        problem.constrain(c.name, c.quantity.expression(model, p), c.kind, bound, c.tolerance)
    return problem


def solve_ipopt(
    study: DesignStudy, problem: DesignProblem, progress: Progress | None = None
) -> OptimizationOutcome:
    """IPOPT on ``problem`` with the study's ``[solver]`` settings (iterations, tolerance,
    Hessian)."""
    return problem.solve(
        max_iterations=study.max_iterations,
        tolerance=study.tolerance,
        progress=progress,
        options=HESSIANS[study.hessian],
    )


def variable_values(outcome: OptimizationOutcome, key: str = "final") -> np.ndarray:
    """The variables' ``key`` values (``"initial"`` or ``"final"``, SI) in the study's order."""
    return np.array([v[key] for v in outcome.variables.values()])


def retrace(study: DesignStudy, model: ArmModel, outcome: OptimizationOutcome) -> dict:
    """The optimum's objective re-traced by the numpy engine (``objective_retraced_numpy``)
    and its relative difference from IPOPT's (``retrace_relative_difference``)."""
    retraced = study.objective.value(model, variable_values(outcome))
    difference = abs(retraced - outcome.objective_final)
    return {
        "objective_retraced_numpy": retraced,
        "retrace_relative_difference": difference / max(abs(outcome.objective_final), 1e-300),
    }


def numeric_functions(
    study: DesignStudy, model: ArmModel
) -> dict[str, Callable[[np.ndarray], float]]:
    """The objective and constraints through the numpy engine (scipy's evaluations)."""
    functions = {c.name: lambda p, q=c.quantity: q.value(model, p) for c in study.constraints}
    return functions | {"objective": lambda p: study.objective.value(model, p)}


def candidates(study: DesignStudy, layout: IntermediateLayout, focal_length: float) -> list:
    """``(label, surfaces)`` starts: the design's lens, or one predesign per glass pair."""
    surfaces = achromat.lens_surfaces(layout)
    if not study.glass_pairs:
        return [("design glasses", surfaces)]
    starts = []
    for pair in study.glass_pairs:
        try:
            start = achromat.predesign(
                surfaces, pair, focal_length, study.wavelengths, layout.wavelength
            )
        except ValueError as error:
            raise InputError(f"{study.source}: glass_pairs: {error}") from None
        starts.append((f"{pair[0]} + {pair[1]}", start))
    return starts


def _final_surfaces(model: ArmModel, values: np.ndarray) -> list:
    """The optimised lens surfaces (the image surface left out)."""
    return list(model.numeric(values).surfaces[:-1])


def run_study(
    study: Any,
    study_path: str | Path,
    out_dir: str | Path,
    *,
    compare: str | None = None,
    progress: Progress | None = None,
) -> OptimizationOutcome:
    """Run a ``design`` study (``study``: its parsed TomlDocument); write DIR/design.toml and
    DIR/report.html; return the outcome of the best glass pair, its ``seconds`` IPOPT's wall
    time over every pair (the whole problem, as the scipy comparison's)."""
    started = time.perf_counter()
    spec = parse_design_study(study, Path(study_path))
    if spec.arm in LAYOUT_ARMS:
        from tiwfs.analysis.optimization.layout_design import run_layout_study

        return run_layout_study(spec, Path(out_dir), compare=compare, progress=progress)
    if spec.arm == PRESCRIPTION:
        from tiwfs.analysis.optimization.prescription_design import run_prescription_study

        return run_prescription_study(spec, Path(out_dir), compare=compare, progress=progress)
    layout = load_design(spec.design_path)
    if not isinstance(layout, IntermediateLayout):
        raise InputError(f"{spec.source}: arm reference_lens needs an intermediate layout design")
    focal = first_order(layout.arms.main, layout.wavelength).efl
    runs = []
    for label, surfaces in candidates(spec, layout, focal):
        model, problem = build(spec, layout, surfaces, focal)
        runs.append((label, surfaces, model, solve_ipopt(spec, problem, progress)))
    feasible = [run for run in runs if run[3].solved] or runs
    label, surfaces, model, outcome = min(feasible, key=lambda run: run[3].objective_final)
    final = variable_values(outcome)
    extra = {
        "glass_pair": label,
        "pairs": {r[0]: {"objective_final": r[3].objective_final, "status": r[3].solver_status}
                  for r in runs},
        **retrace(spec, model, outcome),
    }  # fmt: skip
    outcome = replace(outcome, seconds=sum(run[3].seconds for run in runs))
    scipy = _compare(spec, focal, runs, outcome) if compare == "scipy" else None
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    lens = _final_surfaces(model, final)
    (out / "design.toml").write_text(achromat.design_text(spec.design_text, lens), encoding="utf-8")
    optimised = load_design(out / "design.toml")
    extra |= _measured(spec, layout, optimised)
    extra["total_seconds"] = time.perf_counter() - started
    outcome = replace(outcome, scipy=scipy, extra={**outcome.extra, **extra})
    radius = layout.reference_radius
    before = achromat.lens_system(achromat.lens_surfaces(layout), radius, layout.wavelength)
    sections = _sections(spec, model, final, extra, before)
    write_outcome_report(
        out, "Achromatic reference lens", _summary(spec, outcome), outcome, sections,
        spec.text, spec.source, spec.seed,
    )  # fmt: skip
    return outcome


def _compare(spec: DesignStudy, focal: float, runs: list, ours: OptimizationOutcome):
    """The same problem (every glass pair, same starts) by scipy's SLSQP with finite
    differences of the numpy engine; the ``scipy`` block: the best pair's figures, the time
    over every pair."""
    results = {}
    for label, _, model, _ in runs:
        # A fresh problem on the same model: IPOPT's Opti instance is not reused.
        results[label] = problem_on(spec, model, focal).solve_scipy(
            max_iterations=spec.max_iterations, numeric=numeric_functions(spec, model)
        )
    feasible = [
        k for k, r in results.items() if all(c["satisfied"] for c in r["constraints"].values())
    ]
    best = min(feasible or results, key=lambda k: results[k]["objective_final"])
    seconds = sum(r["seconds"] for r in results.values())
    pairs = {k: {"objective_final": r["objective_final"], "seconds": r["seconds"],
                 "status": r["solver_status"]} for k, r in results.items()}  # fmt: skip
    return {
        **results[best],
        "glass_pair": best,
        "seconds": seconds,
        "speed_ratio": seconds / ours.seconds,
        "pairs": pairs,
    }


def _measured(spec: DesignStudy, before: IntermediateLayout, after) -> dict:
    """The whole reference arm of each design at each wavelength, and the dispersion."""
    rows = {}
    for w in spec.wavelengths:
        rows[f"{w * 1e9:.1f} nm"] = {
            name: layout.at_wavelength(w).summary(terms=4, n=spec.grid)["reference"]["rms_wfe"]
            for name, layout in (("before", before), ("after", after))
        }
    band = (spec.wavelengths[0], spec.wavelengths[-1])
    return {
        "reference_rms_wfe_by_wavelength": rows,
        "dispersion_before": achromat.dispersion(before, band),
        "dispersion_after": achromat.dispersion(after, band),
    }


def _summary(spec: DesignStudy, outcome: OptimizationOutcome) -> str:
    band = f"{spec.wavelengths[0] * 1e9:.0f}-{spec.wavelengths[-1] * 1e9:.0f} nm"
    after = outcome.extra["dispersion_after"]
    return (
        f"The intermediate layout's reference lens was re-optimised for its polychromatic RMS "
        f"WFE over {band} ({len(spec.wavelengths)} wavelengths), glass pair "
        f"{outcome.extra['glass_pair']}. RMS WFE: {outcome.objective_initial * 1e9:.2f} nm at "
        f"the start, {outcome.objective_final * 1e9:.3f} nm at the optimum. The OPD between "
        f"the arms still varies by {after['opd_ptv'] * 1e6:.1f} um across the band (glass "
        f"dispersion): with the delay line zeroing the phase at the centre the fringe "
        f"visibility is {after['visibility_phase_zero']:.4f}; set "
        f"{(after['delay_best'] - after['delay_phase_zero']) * 1e6:+.2f} um further (the "
        f"group delay), it is {after['visibility_best']:.4f}."
    )


def _sections(spec: DesignStudy, model: ArmModel, final: np.ndarray, extra: dict, before) -> list:
    rows = [
        [name, values["before"], values["after"]]
        for name, values in extra["reference_rms_wfe_by_wavelength"].items()
    ]
    table = Table(
        "Reference-arm RMS WFE by wavelength",
        ["wavelength", "before", "after"],
        [[r[0], r[1] * 1e9, r[2] * 1e9] for r in rows],
        units=["", "nm", "nm"],
        formats=[None, ".3f", ".3f"],
        note="The whole reference arm of each design file traced by `tiwfs layout`'s "
        "summary at each wavelength (piston removed).",
    )
    dispersion = Table(
        "Dispersion between the arms",
        ["design", "OPD PTV over band", "visibility, phase zeroed", "visibility, best delay",
         "best delay - phase-zero delay"],
        [[name, extra[key]["opd_ptv"] * 1e6, extra[key]["visibility_phase_zero"],
          extra[key]["visibility_best"],
          (extra[key]["delay_best"] - extra[key]["delay_phase_zero"]) * 1e6]
         for name, key in (("before", "dispersion_before"), ("after", "dispersion_after"))],
        units=["", "um", "", "", "um"],
        formats=[None, ".2f", ".4f", ".4f", ".3f"],
    )  # fmt: skip
    maps = Figure(
        "Reference-lens OPD maps before and after",
        maps_figure([before, model.numeric(final)], spec.wavelengths),
        "Top row: the design's lens as given; bottom row: the optimised one; columns: the "
        "band's first, centre and last wavelength. OPD in nm about the reference sphere "
        "centred on the image point (piston included); each row has its own colour scale.",
    )
    text = (
        f"Re-trace of the optimum by the numpy engine: objective "
        f"{extra['objective_retraced_numpy']:.9e} m (relative difference "
        f"{extra['retrace_relative_difference']:.1e})."
    )
    return [Section("The lens across the band", text, [table, dispersion], [maps])]


def maps_figure(systems, wavelengths):
    """OPD maps of two lens systems (before, after) at three wavelengths of the band."""
    figure = agg_figure(figsize=(10, 6.2), layout="constrained")
    picks = [wavelengths[0], wavelengths[len(wavelengths) // 2], wavelengths[-1]]
    rows = []
    for row, system in enumerate(systems):
        label = "as designed" if row == 0 else "optimised"
        maps = [pupil_map(system, 64, wavelength=w) for w in picks]
        rows.append([(m.opd * 1e9, m.mask, f"{label}, {w * 1e9:.0f} nm")
                     for w, m in zip(picks, maps, strict=True)])  # fmt: skip
    opd_rows(figure, rows)
    return figure
