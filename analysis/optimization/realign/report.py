"""The report of a realignment study (problem 3), through the shared writer of
:mod:`tiwfs.analysis.optimization.solver.report` (trial 0's motions, each trial's residual as a
constraint, the first solve's convergence): then the maps before and after, the residual per
pass against twice the sensor's own error, and each trial's motions."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from tiwfs.analysis.optimization.solver.report import nm_text, write_outcome_report
from tiwfs.analysis.reporting.canvas import agg_figure
from tiwfs.analysis.reporting.content import Figure, Section, Table
from tiwfs.optics.evaluation.metrics import remove_tilt

NM = 1e9


def traced_map(layout, n: int = 96) -> tuple[np.ndarray, float]:
    """The main arm's traced OPD on an ``n x n`` grid over the main pupil's full disk (the
    central obscuration included: the region the residual and its bound are judged on,
    :func:`~tiwfs.analysis.optimization.realign.measurement.residual_wfe`), piston and tilt
    removed over the valid rays, NaN elsewhere, metres; and the grid's half width."""
    radius = layout.arms.geometry.pupil_radius
    axis = (np.arange(n) - (n - 1) / 2) * (2 * radius / n)
    x, y = np.meshgrid(axis, axis)
    inside = x**2 + y**2 <= radius**2
    opd = np.full(x.shape, np.nan)
    values, valid = layout.arms.main_map(x[inside], y[inside])
    opd[inside] = np.where(valid, values, np.nan)
    return remove_tilt(np.nan_to_num(opd), np.isfinite(opd), axis, axis), radius


def maps_figure(trial: dict, sensor_error: float):
    """Trial 0: the retrieved map of the first pass, that of the last (over the sensor's
    pupil, the obscured annulus), and the traced residual after the last correction (over
    the full disk, where its RMS and the bound are judged)."""
    steps = trial["steps"]
    fig = agg_figure(figsize=(12, 3.8))
    axes = fig.subplots(1, 3)
    after, radius = traced_map(steps[-1].layout)
    panels = [
        (steps[0].measurement.retrieval, "retrieved, pass 1 (misaligned)"),
        (steps[-1].measurement.retrieval, f"retrieved, pass {len(steps)}"),
    ]
    for ax, (retrieval, title) in zip(axes, panels, strict=False):
        wfe = np.where(retrieval.mask, retrieval.wfe, np.nan) * NM
        extent = [retrieval.x[0], retrieval.x[-1], retrieval.y[0], retrieval.y[-1]]
        image = ax.imshow(wfe, origin="lower", extent=extent, cmap="RdBu_r")
        fig.colorbar(image, ax=ax, label="WFE [nm]", shrink=0.8)
        ax.set_title(f"{title}\nRMS {nm_text(float(np.nanstd(wfe)))} (annulus)", fontsize=9)
    image = axes[2].imshow(after * NM, origin="lower", extent=[-radius, radius, -radius, radius],
                           cmap="RdBu_r")  # fmt: skip
    fig.colorbar(image, ax=axes[2], label="WFE [nm]", shrink=0.8)
    residual, bound = nm_text(steps[-1].residual * NM), nm_text(2 * sensor_error * NM)
    axes[2].set_title(f"traced residual, pass {len(steps)} (truth)\nRMS {residual} over the "
                      f"full disk\n(bound {bound}, on the full disk)", fontsize=9)  # fmt: skip
    for ax in axes:
        ax.set(xlabel="x [m]", ylabel="y [m]")
    fig.tight_layout()
    return fig


def passes_figure(trials: list[dict], sensor_error: float):
    """Residual WFE against pass, every trial, with twice the sensor's own error."""
    fig = agg_figure(figsize=(6, 3.6))
    ax = fig.subplots()
    for k, trial in enumerate(trials):
        values = [trial["before"], *(s.residual for s in trial["steps"])]
        ax.semilogy(range(len(values)), np.array(values) * NM, "o-", label=f"trial {k}")
    ax.axhline(2 * sensor_error * NM, color="k", ls="--", label="2 x sensor's own error")
    ax.set(xlabel="pass (0: misaligned)", ylabel="traced residual WFE RMS [nm]",
           title="Closed-loop realignment")  # fmt: skip
    ax.set_xticks(range(max(len(t["steps"]) for t in trials) + 1))
    ax.grid(alpha=0.3, which="both")
    ax.legend(fontsize=7, ncol=2)
    fig.tight_layout()
    return fig


def _units(names) -> list[tuple[str, float]]:
    return [("arcsec", np.degrees(1) * 3600) if "tilt" in n else ("um", 1e6) for n in names]


def trials_table(trials: list[dict], names, bound: float) -> Table:
    """Per trial: the perturbation, the total command, the residual before and after."""
    units = _units(names)
    rows = []
    for k, trial in enumerate(trials):
        command = trial["steps"][-1].command
        rows.append([k, *(trial["perturbation"].get(n, 0.0) * f for n, (_, f) in
                          zip(names, units, strict=True)),
                     *(c * f for c, (_, f) in zip(command, units, strict=True)),
                     trial["before"] * NM, trial["steps"][-1].residual * NM,
                     len(trial["steps"]), trial["steps"][-1].converged,
                     trial["steps"][-1].residual <= bound])  # fmt: skip
    columns = ["trial", *(f"{n}" for n in names), *(f"command {n}" for n in names),
               "residual before", "residual after", "passes", "converged", "within 2x"]  # fmt: skip
    unit_row = ["", *(u for u, _ in units), *(u for u, _ in units), "nm", "nm", "", "", ""]
    return Table(
        "Trials",
        columns,
        rows,
        units=unit_row,
        formats=[None, *[".3g"] * (2 * len(names)), ".4g", ".3g", None, None, None],
    )


def null_space_table(outcome, names) -> Table:
    """The motion combinations the on-axis terms cannot see, and what each trial leaves of
    them (the truth, in scales)."""
    rows = [[entry["in_words"], *(entry["combination"][n] for n in names),
             max(abs(v) for v in entry["left_per_trial"])]
            for entry in outcome.extra["null_space"]]  # fmt: skip
    return Table("Unseen combinations (null space of on-axis focus and coma)",
                 ["per unit of the largest", *names, "largest left, any trial"], rows,
                 units=["", *[""] * len(names), "scales"],
                 formats=[None, *[".3f"] * len(names), ".3g"],
                 note="Coefficients per scale of each motion (unit vector). Moving M2 along a "
                 "combination changes no measured term to first order: the loop neither sees "
                 "nor corrects it, and the regularisation keeps the command's share of it "
                 "small. An off-axis field point's astigmatism (a binodal term decenter and "
                 "tilt make in different ratios) or the re-pointing actuator's reading would "
                 "bound it; this study measures on axis only.")  # fmt: skip


def write_realign_report(out: Path, parsed, trials: list[dict], outcome) -> None:
    """``report.html`` of a realignment study in ``out``."""
    names = tuple(parsed.scales)
    bound = 2 * parsed.sensor_error
    worst = max(t["steps"][-1].residual for t in trials)
    unseen = "; ".join(e["in_words"] for e in outcome.extra["null_space"]) or "none"
    summary = (
        f"{len(trials)} misalignments of M2 within the study's draw ranges "
        f"were each focused (the detector moved to the sharpest frame), measured by the "
        f"sensor (frame simulated from the traced layout, retrieved from the frame alone), "
        f"solved for the M2 motions by IPOPT on the symbolic trace, and corrected, until the "
        f"reading fell within {nm_text(outcome.extra['convergence_threshold'] * NM)} (twice "
        f"what the sensor reads on the aligned design) or {parsed.passes} passes. "
        f"{outcome.solver_status.capitalize()}. The worst traced residual is "
        f"{nm_text(worst * NM)} RMS (full disk) against twice the sensor's own error, "
        f"{nm_text(bound * NM)}: "
        f"{'within' if worst <= bound else 'NOT within'} it. On-axis focus and coma cannot "
        f"see {len(outcome.extra['null_space'])} combination(s) of the motions: {unseen}."
    )
    sections = [
        Section("Residual maps", "Trial 0 (every toleranced motion at +3 sigma).", [],
                [Figure("Before and after", maps_figure(trials[0], parsed.sensor_error),
                        "Left and middle: the sensor's retrieved maps (piston removed, tilt "
                        "kept: the sensor measures the tilt between the arms), over the "
                        "sensor's pupil (the annulus the obscuration leaves); right: the "
                        "traced main-arm residual, piston and tilt removed, over the full "
                        "disk, the region its RMS and the bound are judged on.")]),
        Section("Passes", "Each pass re-points the reference (the instrument's own actuator), "
                "measures, solves and moves M2.", [trials_table(trials, names, bound)],
                [Figure("Residual per pass", passes_figure(trials, parsed.sensor_error),
                        "Traced residual WFE after each pass, log scale.")]),
        Section("What the measurement cannot see", "", [null_space_table(outcome, names)], []),
    ]  # fmt: skip
    write_outcome_report(out, f"Realignment: {parsed.name}", summary, outcome, sections,
                         parsed.text, "optimize study", parsed.seed)  # fmt: skip
