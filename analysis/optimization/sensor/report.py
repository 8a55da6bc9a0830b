"""The report of a sensor-configuration study (problem 2), through the shared writer of
:mod:`tiwfs.analysis.optimization.solver.report` (variables, constraint, convergence): then the
fitted laws against their sweeps, the optimum's error budget and the Fourier-engine check."""

from __future__ import annotations

from pathlib import Path

import numpy as np
from matplotlib.ticker import FormatStrFormatter, LogLocator, NullFormatter

from tiwfs.analysis.optimization.sensor.laws import TERMS, SensorLaws
from tiwfs.analysis.optimization.sensor.solve import model_grid, optimum_point
from tiwfs.analysis.optimization.solver.report import nm_text, write_outcome_report
from tiwfs.analysis.reporting.canvas import agg_figure
from tiwfs.analysis.reporting.content import Figure, Section, Table

NM = 1e9


def laws_figure(laws: SensorLaws):
    """Three panels: the rim law, the bandwidth law and the photon-noise factor against the
    sweep points they were fitted to."""
    fig = agg_figure(figsize=(11, 3.6))
    rim_ax, band_ax, noise_ax = fig.subplots(1, 3)
    rim = laws.samples["rim"]
    rho, b = np.array(rim["rho"]), np.array(rim["b"])
    line = np.geomspace(rho.min() * 0.9, rho.max() * 1.1, 50)
    # One fitted line per measured series (the law at that series' B/R), dashed in turn:
    # the reference arm's share is small, so the lines nearly coincide.
    for k, value in enumerate(sorted(set(b))):
        pick = b == value
        (mark,) = rim_ax.plot(rho[pick], np.array(rim["rms"])[pick] * NM, "o",
                              label=f"measured, B/R = {value:g}")  # fmt: skip
        model = np.hypot(laws.a * line**laws.p, laws.gamma * laws.w0 * line**laws.e * value**laws.c)
        rim_ax.plot(line, model * NM, "-" if k % 2 == 0 else "--", color=mark.get_color(), lw=1,
                    label=f"fitted law, B/R = {value:g}")  # fmt: skip
    rim_ax.set(xscale="log", yscale="log", xlabel="r / R", ylabel="noiseless error RMS [nm]",
               title=f"rim: {laws.a * NM:.3g} nm (r/R)^{laws.p:.3g}")  # fmt: skip
    band = laws.samples["bandwidth"]
    smear = np.array(band["bf"])
    line = np.geomspace(smear.min() * 0.9, smear.max() * 1.1, 50)
    band_ax.plot(smear, np.array(band["excess"]) * NM, "o", label="measured")
    band_ax.plot(line, laws.beta * line**laws.q * NM, "k-", lw=1, label="fitted law")
    band_ax.set(xscale="log", yscale="log", xlabel="(B / R) (dl / l)",
                ylabel="bandwidth error RMS [nm]",
                title=f"bandwidth: {laws.beta * NM:.3g} nm (b f)^{laws.q:.3g}")  # fmt: skip
    noise = laws.samples["photon_noise"]
    for value in sorted(set(noise["rho"])):
        pick = np.array(noise["rho"]) == value
        (mark,) = noise_ax.plot(np.array(noise["photons"])[pick], np.array(noise["ratio"])[pick],
                                "o", label=f"measured, r/R = {value:g}")  # fmt: skip
        noise_ax.axhline(
            laws.kappa * value**laws.s,
            color=mark.get_color(),
            lw=1,
            ls=":",
            label=f"fitted {laws.kappa:.3g} (r/R)^{laws.s:.3g}, r/R = {value:g}",
        )
    noise_ax.set(xscale="log", xlabel="photons per frame", ylabel="map noise / per-pixel law",
                 title="photon noise", ylim=(0, max(1.5, max(noise["ratio"]) * 1.2)))  # fmt: skip
    for ax in (rim_ax, band_ax, noise_ax):
        # Log axes labelled at 1, 2, 5 x 10^k in plain numbers (the default minor labels
        # overlap, and without them a decade-wide axis shows one label).
        axes = (ax.xaxis, ax.yaxis) if ax is not noise_ax else (ax.xaxis,)
        for axis in axes:
            axis.set_major_locator(LogLocator(subs=(1.0, 2.0, 5.0)))
            axis.set_major_formatter(FormatStrFormatter("%g"))
            axis.set_minor_formatter(NullFormatter())
        ax.grid(alpha=0.3, which="both")
        ax.legend(fontsize=7)
    fig.tight_layout()
    return fig


def check_figure(laws: SensorLaws, conditions, point, rows: list[dict], step: float):
    """The modelled total along each variable through the optimum, with the Fourier
    engine's measured points."""
    fig = agg_figure(figsize=(11, 3.6))
    axes = fig.subplots(1, 3, sharey=True)
    factors = np.linspace(1 - 1.5 * step, 1 + 1.5 * step, 61)
    labels = {"rho": "r / R", "b": "B / R", "f": "dl / l"}
    measured = {row["label"]: row for row in rows}
    for ax, (name, label) in zip(axes, labels.items(), strict=True):
        centre = getattr(point, name)
        model = model_grid(laws, conditions, point, name, factors * centre)
        ax.plot(factors * centre, model * NM, "k-", lw=1, label="fitted laws")
        key = {"rho": "r/R", "b": "B", "f": "bandwidth"}[name]
        picks = [measured["optimum"]] + [r for lab, r in measured.items() if lab.startswith(key)]
        ax.plot([r[name] for r in picks], [r["measured"] * NM for r in picks], "o",
                color="tab:red", label="Fourier engine (measured)")  # fmt: skip
        ax.axvline(centre, color="grey", ls=":", label="optimum")
        if name == "b":
            ax.axvspan(ax.get_xlim()[0], 3 + point.rho, color="tab:orange", alpha=0.15,
                       label="B < 3R + r (lobes overlap)")  # fmt: skip
            for row in picks:
                if row["overlap"]:  # far above the others: named, not drawn off the axes
                    ax.annotate(f"{row['label']}: {nm_text(row['measured'] * NM)}\n(off scale)",
                                (row["b"], 0.5), xycoords=("data", "axes fraction"),
                                ha="center", fontsize=7, color="tab:red")  # fmt: skip
        ax.set(xlabel=label, title=f"through the optimum along {label}")
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7)
    axes[0].set_ylabel("total error RMS [nm]")
    top = max(r["measured"] for r in rows if not r["overlap"]) * NM
    axes[0].set_ylim(0, 1.4 * top)
    fig.tight_layout()
    return fig


def _tables(laws, outcome, rows, point, conditions) -> list[Table]:
    law_table = Table("Fitted laws", ["law", "coefficients", "fit residual (RMS relative)",
                                      "valid for"], laws.table())  # fmt: skip
    budget = outcome.extra["breakdown"]
    photons = conditions.photons(point.rho, point.f)
    budget_table = Table(
        "Error budget at the optimum (model)",
        ["term", "value"],
        [*([t, budget[t] * NM] for t in TERMS), ["total", outcome.objective_final * NM],
         ["visibility", budget["visibility"]], ["photons per frame", photons]],
        units=["", ""], by_rows=True,
        note="Terms in nm RMS, added in quadrature; the visibility divides the photon noise.",
    )  # fmt: skip
    check = Table(
        "Fourier-engine check",
        ["point", "r/R", "B/R", "dl/l", "photons", "measured", "modelled", "lobes overlap"],
        [[r["label"], r["rho"], r["b"], r["f"], r["photons"], r["measured"] * NM,
          r["modelled"] * NM, r["overlap"]] for r in rows],
        units=["", "", "", "", "", "nm", "nm", ""],
        formats=[None, ".4f", ".4f", ".4f", ".3g", ".3f", ".3f", None],
    )  # fmt: skip
    delays = Table(
        "The delay's sign at the optimum",
        ["residual delay", "measured", "modelled"],
        [[d["delay"] * 1e6, d["measured"] * NM, d["modelled"] * NM]
         for d in outcome.extra.get("delay_check", [])],
        units=["um", "nm", "nm"], formats=[".3g", ".3f", ".3f"],
        note="The same frames' photons and seeds at +d, 0 and -d: the model's signed delay term "
        "(eta d f / lambda in the bandwidth law) against the Fourier engine. eta refitted "
        "by the engine (noiseless) at the optimum, re-solving until its sign stays: "
        + "; ".join(f"eta = {r['eta'] * 1e9:.4g} nm at r/R {r['rho']:.4f}, B/R {r['b']:.4f}, "
                    f"dl/l {r['f']:.4f}" for r in outcome.extra.get("delay_refits", []))
        + ".",
    )  # fmt: skip
    return [law_table, budget_table, check, delays]


def write_sensor_report(out: Path, parsed, laws, outcome, rows, check) -> None:
    """``report.html`` (and the tables) for a sensor study in ``out``."""
    conditions = parsed.conditions
    point = optimum_point(outcome, conditions)
    laws_table, budget, check_table, delay_table = _tables(laws, outcome, rows, point, conditions)
    verdict = "within" if check["satisfied"] else "NOT within"
    summary = (
        f"The sensor's total error for a magnitude {conditions.star.magnitude:g} star "
        f"({conditions.star.band} band, {conditions.star.exposure:g} s frames) is modelled by "
        "four laws fitted to Fourier-engine sweeps (section 1), minimised over r/R, B and the "
        f"bandwidth by IPOPT (section 2: {outcome.solver_status}), then measured with the "
        f"Fourier engine at the optimum and at +-{parsed.step:.0%} of each variable "
        f"(section 3). The optimum's measured error is {check['ratio']:.3f} times the best "
        f"measured point ({check['best']}): {verdict} {check['tolerance']:.0%}."
    )
    sections = [
        Section("Fitted laws", "Each law's form, coefficients, fit residual and the range it "
                "was fitted over (docs/optimization.md, Problem 2).", [laws_table],
                [Figure("Laws against their sweeps", laws_figure(laws),
                        "Left: noiseless monochromatic error against r/R, with the fitted "
                        "law at each series' B/R (the lines nearly coincide: the reference "
                        "arm's share is small); middle: the error the band adds (in "
                        "quadrature) against (B/R)(dl/l); right: the map's photon noise over "
                        "the per-pixel law of docs/noise.md, the fitted law at each r/R.")]),
        Section("Optimum", "IPOPT on the fitted laws, exact derivatives by casadi (the "
                "variables, the constraint and the convergence are in the section above).",
                [budget]),
        Section("Fourier-engine check", f"Frames simulated with the star's photon noise "
                f"({parsed.verify_seeds} seeds), the band and a residual delay of "
                f"{conditions.delay * 1e6:g} um, retrieved from the frame alone.",
                [check_table, delay_table],
                [Figure("Model and measurement through the optimum",
                        check_figure(laws, conditions, point, rows, parsed.step),
                        "Black: the fitted laws' total along one variable, the others at the "
                        "optimum; red: the Fourier engine's measured error.")]),
    ]  # fmt: skip
    write_outcome_report(out, f"Sensor configuration: {parsed.name}", summary, outcome,
                         sections, parsed.text, "optimize study", parsed.seed)  # fmt: skip
