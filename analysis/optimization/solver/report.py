"""The one report writer of ``tiwfs optimize``, for every study kind.

:func:`write_outcome_report` writes ``report.html`` (and ``tables/*.csv``) through
:func:`tiwfs.analysis.reporting.report.write_report`: first the outcome's own section (the
variable table, the constraint table, the convergence of the objective and of the
constraint violation, and the scipy comparison when there is one), then the kind's sections
(maps, measured figures).  ``results.json`` is the outcome's
(:meth:`~tiwfs.analysis.optimization.solver.outcome.OptimizationOutcome.to_json`), written by
the CLI.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import numpy as np

from tiwfs.analysis.optimization.solver.outcome import OptimizationOutcome
from tiwfs.analysis.reporting.canvas import agg_figure
from tiwfs.analysis.reporting.report import Figure, Section, Table, write_report


def outcome_section(outcome: OptimizationOutcome) -> Section:
    """Variables, constraints and convergence of one run."""
    variables = Table(
        "Variables",
        ["variable", "initial", "final", "lower", "upper", "unit"],
        [
            [name, v["initial"], v["final"], v["lower"], v["upper"], v["unit"]]
            for name, v in outcome.variables.items()
        ],
        formats=[None, ".9g", ".9g", ".6g", ".6g", None],
        note="Values in SI units (the unit column); bounds as the study gives them.",
    )
    constraints = Table(
        "Constraints",
        ["constraint", "value", "kind", "bound", "satisfied"],
        [
            [name, c["value"], c["kind"], c["bound"], c["satisfied"]]
            for name, c in outcome.constraints.items()
        ],
        formats=[None, ".10g", None, ".10g", None],
        note="At the last iterate; satisfied to the constraint's relative tolerance.",
    )
    tables = [variables, constraints]
    if outcome.scipy is not None:
        s = outcome.scipy
        tables.append(
            Table(
                "IPOPT against scipy",
                ["solver", "objective initial", "objective final", "iterations", "seconds"],
                [
                    [
                        "IPOPT (exact derivatives)",
                        outcome.objective_initial,
                        outcome.objective_final,
                        outcome.iterations,
                        outcome.seconds,
                    ],
                    [
                        f"scipy {s['method']} (finite differences)",
                        s["objective_initial"],
                        s["objective_final"],
                        s["iterations"],
                        s["seconds"],
                    ],
                ],
                formats=[None, ".6g", ".6g", None, ".3f"],
                note=f"Objective in {outcome.extra.get('objective_unit', 'SI')}.",
            )  # fmt: skip
        )
    text = (
        f"Solver status: {outcome.solver_status} after {outcome.iterations} iterations "
        f"({outcome.seconds:.2f} s). Objective `{outcome.extra.get('objective_name', '')}`: "
        f"{outcome.objective_initial:.6g} to {outcome.objective_final:.6g} "
        f"{outcome.extra.get('objective_unit', '')}."
    )
    figures = []
    history = outcome.extra.get("history", {})
    if history.get("objective"):
        figures.append(
            Figure(
                "Convergence",
                convergence_figure(
                    history, outcome.extra.get("objective_unit", ""), bool(outcome.constraints)
                ),
                "Left: the objective at each IPOPT iteration (log scale). Right: the largest "
                "constraint violation IPOPT reports (scaled constraints, log scale), where "
                "the study has constraints.",
            )
        )
    return Section("Optimisation result", text, tables, figures)


def convergence_figure(history: dict, unit: str, constrained: bool = True):
    """Objective and (where the study has constraints) constraint violation against the
    iteration."""
    figure = agg_figure(figsize=(9, 3.4) if constrained else (4.8, 3.4), layout="constrained")
    if not constrained:
        left = figure.subplots()
        _objective_panel(left, history, unit)
        return figure
    left, right = figure.subplots(1, 2)
    _objective_panel(left, history, unit)
    violation = np.asarray(history.get("violation", []), dtype=float)
    right.semilogy(np.arange(violation.size), np.maximum(violation, 1e-17), "o-", ms=3, color="C3")
    right.set_xlabel("iteration")
    right.set_ylabel("constraint violation (relative)")
    right.grid(True, alpha=0.3)
    return figure


def _objective_panel(axes, history: dict, unit: str) -> None:
    """The objective at each iteration, log scale (its magnitude: a signed objective's sign
    is in the table)."""
    objective = np.abs(np.asarray(history["objective"], dtype=float))
    axes.semilogy(np.arange(objective.size), np.maximum(objective, 1e-300), "o-", ms=3)
    axes.set_xlabel("iteration")
    axes.set_ylabel(f"objective [{unit}]" if unit else "objective")
    axes.grid(True, alpha=0.3)


def opd_rows(figure, rows: Sequence[Sequence[tuple[np.ndarray, np.ndarray, str]]]) -> None:
    """Draw rows of OPD maps on ``figure``, each ``(opd in nm, mask, title)``: one colour scale
    per row, symmetric about zero, and one colour bar per row."""
    axes = np.asarray(figure.subplots(len(rows), len(rows[0]), squeeze=False))
    for row, maps in enumerate(rows):
        extent = max(float(np.abs(opd[mask]).max()) for opd, mask, _ in maps) or 1.0
        for column, (opd, mask, title) in enumerate(maps):
            image = axes[row, column].imshow(
                np.where(mask, opd, np.nan), cmap="RdBu_r", vmin=-extent, vmax=extent,
                origin="lower",
            )  # fmt: skip
            axes[row, column].set_title(title)
            axes[row, column].set_xticks([])
            axes[row, column].set_yticks([])
        figure.colorbar(image, ax=axes[row, :], label="OPD [nm]", shrink=0.9)


def write_outcome_report(
    out_dir: str | Path,
    title: str,
    summary: str,
    outcome: OptimizationOutcome,
    sections: Sequence[Section],
    inputs_text: str,
    inputs_name: str,
    seed: int | None,
) -> Path:
    """Write ``report.html``: the outcome's section, then ``sections``; returns its path."""
    paths = write_report(
        out_dir,
        title,
        summary,
        [outcome_section(outcome), *sections],
        inputs_text,
        inputs_name,
        seed,
        outcome.to_json(),
        seed_text=None if seed is not None else "none (a design optimisation draws nothing)",
    )
    return paths["report.html"]
