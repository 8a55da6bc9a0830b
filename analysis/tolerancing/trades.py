"""Configuration trade studies: the three layouts of one telescope side by side.

``tiwfs trade DESIGNS... --out DIR`` evaluates each design with the same criterion settings
and writes one report comparing, per layout: the nominal retrieval error and an error budget
(sensitivity to a common set of tolerances, RSS), the sensitivity ranking, ``C_A`` and the
relative SNR (the paper, section 4: the phase signal ``2 A'^2 C_A C`` makes the SNR grow as
``S C_A``, ``S = pi r^2`` the reference area), the delay-line range and setting, the
bandwidth limit and the number of reflections per arm.
"""

from __future__ import annotations

import math
from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np

from tiwfs.analysis.execution.runner import run_trials
from tiwfs.analysis.execution.store import TrialStore, study_key
from tiwfs.analysis.reporting import report
from tiwfs.analysis.reporting.canvas import agg_figure
from tiwfs.analysis.tolerancing.analyses import Study, Tolerance, display_value, sensitivity
from tiwfs.analysis.tolerancing.criterion import Evaluator, Settings
from tiwfs.analysis.tolerancing.sweeps import probed
from tiwfs.configurations.design_file import load_design
from tiwfs.configurations.layout import Layout

NM = 1e9

#: Tolerances every layout shares (SI), and the ones named per layout kind.
COMMON = {"m2_decenter_x": 10e-6, "m2_decenter_y": 10e-6, "m2_tilt_x": 5e-5}
SPECIFIC = {
    "fizeau": {"fold_tilt_x": 5e-6, "delay_error": 1e-6},
    "intermediate": {"fold_tilt_x": 5e-6, "delay_error": 1e-6, "lens_decenter_x": 50e-6},
    "michelson": {"periscope_tilt_x": 5e-6, "stretch_error": 1e-6, "injection_offset_x": 1e-6},
}
BANDWIDTHS = (0.0, 0.005, 0.01, 0.02, 0.05, 0.1)
#: What the report says in place of a seed: a trade's frames are noiseless.
UNSEEDED_TEXT = "not needed (noiseless frames, nothing drawn at random)"


def trade_tolerances(layout: Layout) -> tuple[Tolerance, ...]:
    """The common tolerances plus the layout's own (uniform distributions, +-value)."""
    values = {**COMMON, **SPECIFIC[layout.KIND]}
    return tuple(Tolerance(name, value, "uniform") for name, value in values.items())


def bandwidth_limit(layout: Layout, settings: Settings, growth: float = 1.5) -> float:
    """Largest ``dl / lambda`` (linear interpolation) keeping the error below ``growth`` times
    its monochromatic value; ``inf`` beyond the largest band tried."""
    errors = [Evaluator(layout, replace(settings, bandwidth=f * layout.arms.wavelength,
                                        spectral_samples=9)).evaluate(layout)["rms"]
              for f in BANDWIDTHS]  # fmt: skip
    limit = growth * errors[0]
    for k in range(1, len(BANDWIDTHS)):
        if errors[k] > limit:
            f0, f1, e0, e1 = BANDWIDTHS[k - 1], BANDWIDTHS[k], errors[k - 1], errors[k]
            return f0 + (f1 - f0) * (limit - e0) / (e1 - e0)
    return math.inf


def trade_row(layout: Layout, settings: Settings) -> dict[str, Any]:
    """Everything the trade compares, for one layout (SI units)."""
    study = Study(layout, settings, trade_tolerances(layout), ("focus", "pointing", "delay"))
    ranking = sensitivity(study)
    arms = layout.arms
    r = arms.geometry.reference_radius
    name, setting, stroke, _ = layout.actuator()
    return {
        "layout": layout.KIND,
        "nominal_error": ranking["nominal"],
        "budget_rss": ranking["rss"],
        "ranking": ranking["rows"],
        "amplitude_ratio": arms.amplitude_ratio,
        "relative_snr": math.pi * r**2 * arms.amplitude_ratio,
        "actuator": name,
        "actuator_stroke": stroke,
        "path_balance": layout.path_balance,
        "bandwidth_limit": bandwidth_limit(layout, settings),
        "main_reflections": arms.main_reflections,
        "reference_reflections": arms.reference_reflections,
        "coupling": getattr(layout, "coupling", None),
    }


def trade_trial(index: int, rng: np.random.Generator, context: tuple) -> dict[str, Any]:
    """Design ``index``'s row (:func:`trade_row`), one trial of
    :func:`tiwfs.analysis.execution.runner.run_trials` (module-level, picklable); ``context``
    is ``(layouts, settings)``.  ``rng`` goes unused: the frames are noiseless."""
    layouts, settings = context
    layout = layouts[index]
    # The same probe WFE for every layout when none is given: a flat wavefront hides errors.
    return trade_row(layout, probed(settings, layout.arms.wavelength))


def _figure(rows: list[dict]):
    """Grouped bars of each tolerance's signed criterion change, per layout (symlog axis); a
    tolerance a layout does not have is marked "n/a" in its colour, not drawn as a zero bar."""
    names = sorted({item["name"] for row in rows for item in row["ranking"]})
    fig = agg_figure(figsize=(8, 4.6))
    ax = fig.subplots()
    width = 0.8 / len(rows)
    # Signed, nm: a tolerance that lowers the error (a negative change) points down.
    changes = [{item["name"]: item["change"] * NM for item in row["ranking"]} for row in rows]
    values = [value for change in changes for value in change.values()]
    for k, (row, change) in enumerate(zip(rows, changes, strict=True)):
        at = np.arange(len(names)) + k * width
        ax.bar(at, [change.get(n, 0.0) for n in names], width, label=row["layout"], color=f"C{k}")
        # A dash on every computed value, so that a change too small for a bar (a
        # compensated delay error) still shows it was computed.
        present = [i for i, n in enumerate(names) if n in change]
        dashes = [change[names[i]] for i in present]
        ax.plot(at[present], dashes, ls="none", marker="_", ms=9, mew=2, color=f"C{k}")
        for x, name in zip(at, names, strict=True):
            if name not in change:
                ax.text(x, 0.0, "n/a", rotation=90, ha="center", va="bottom", fontsize=8,
                        color=f"C{k}")  # fmt: skip
    ax.set_xticks(
        np.arange(len(names)) + width * (len(rows) - 1) / 2,
        names,
        rotation=30,
        ha="right",
        fontsize=8,
    )
    ax.axhline(0.0, color="black", linewidth=0.8)
    ax.set_xlabel(
        "tolerance at its +- value (dash: computed change; n/a: not a degree of freedom of "
        "that layout)",
        fontsize=9,
    )
    ax.set_ylabel("worst criterion change [nm]\n(symlog, linear within +-0.001 nm)")
    ax.set_title("Sensitivity of each layout to the trade tolerances (compensators solved)")
    ax.set_yscale("symlog", linthresh=1e-3)
    # Headroom (a factor 3 on the log part) so that the largest bars and the labels fit.
    low, high = min(values, default=0.0), max(values, default=0.0)
    ax.set_ylim(-3 * max(-low, 1e-3) if low < 0 else -1e-3, 3 * max(high, 1e-2))
    ax.legend(loc="upper right", fontsize=8)
    fig.tight_layout()
    return fig


def format_trade(rows: list[dict], designs: list[str | Path]) -> str:
    """The terminal summary of a trade: per design its error, budget and sensitivity ranking."""
    lines = []
    for row, design in zip(rows, designs, strict=True):
        lines.append(
            f"{row['layout']} ({Path(design).name}): nominal error "
            f"{row['nominal_error'] * NM:.4g} nm RMS, "
            f"budget (RSS) {row['budget_rss'] * NM:.4g} nm, C_A {row['amplitude_ratio']:.4g}"
        )
        # Each tolerance in its own unit (µm, arcsec), as the report shows it, not in SI.
        layout = load_design(design)
        lines.append(f"  {'tolerance':<22} {'+- value':>16} {'worst change [nm]':>18}")
        for item in row["ranking"]:
            value, unit = display_value(layout, item["name"], item["value"])
            shown = f"{value:.4g} {unit}".rstrip()
            lines.append(f"  {item['name']:<22} {shown:>16} {item['change'] * NM:>+18.4g}")
    return "\n".join(lines)


def run_trade(
    designs: list[str | Path],
    out: str | Path,
    settings: Settings,
    wavelengths: tuple[float, float] | None = None,
    **runner: Any,
) -> tuple[dict[str, Path], list[dict[str, Any]]]:
    """Evaluate each design and write the comparison report under ``out``; ``wavelengths``:
    the range of wavelengths the designs may give (as for
    :func:`~tiwfs.configurations.design_file.load_design`).

    Each design is one trial of :func:`~tiwfs.analysis.execution.runner.run_trials`, stored
    in ``out``'s trial store; ``runner`` goes to it (``resume``, ``scheduler``, ``workers``,
    ``progress``), as for ``tiwfs tolerance``.  Returns the report's paths (as
    :func:`~tiwfs.analysis.reporting.report.write_report`) and the rows of :func:`trade_row`,
    one per design.  Nothing is drawn at random (the frames are noiseless), so a trade needs
    no seed and gives identical numbers on any executor and in any order.
    """
    if not designs:
        raise ValueError("a trade needs at least one design")
    layouts = [load_design(path, wavelengths) for path in designs]
    key = study_key(function="trade_trial/1", layouts=[repr(layout) for layout in layouts],
                    settings=repr(settings))  # fmt: skip
    Path(out).mkdir(parents=True, exist_ok=True)
    with TrialStore.in_directory(out, key) as store:
        rows = list(run_trials(trade_trial, len(layouts), store, context=(layouts, settings),
                               **runner))  # fmt: skip
    for row in rows:
        # The store keeps JSON, where an unbounded limit (beyond the widest band) reads null.
        if row["bandwidth_limit"] is None:
            row["bandwidth_limit"] = math.inf
    comparison = report.Table(
        "Layouts side by side",
        [
            "quantity",
            *[f"{r['layout']} ({Path(d).name})" for r, d in zip(rows, designs, strict=True)],
        ],
        [
            ["nominal retrieval error [nm RMS]", *[r["nominal_error"] * NM for r in rows]],
            ["error budget, RSS of the tolerances [nm RMS]", *[r["budget_rss"] * NM for r in rows]],
            ["most sensitive tolerance", *[r["ranking"][0]["name"] for r in rows]],
            ["C_A", *[r["amplitude_ratio"] for r in rows]],
            ["relative SNR, pi r^2 C_A [m^2]", *[r["relative_snr"] for r in rows]],
            ["path actuator", *[r["actuator"] for r in rows]],
            ["actuator stroke [m]", *[r["actuator_stroke"] for r in rows]],
            ["fixed path balance [m]", *[r["path_balance"] for r in rows]],
            ["bandwidth limit dl/lambda (error x1.5)", *[r["bandwidth_limit"] for r in rows]],
            [
                "mirrors, main / reference",
                *[f"{r['main_reflections']} / {r['reference_reflections']}" for r in rows],
            ],
            ["fibre coupling", *[r["coupling"] for r in rows]],
        ],  # fmt: skip
        note="Same criterion settings for every layout; tolerances uniform, compensators solved.",
        by_rows=True,
    )
    figure = report.Figure(
        "Sensitivity by layout",
        _figure(rows),
        "Criterion change at each tolerance's worst sign, per layout; a negative change (the "
        "tolerance lowers the error) is drawn below zero. Symmetric log axis, linear within "
        "+-0.001 nm.",
    )
    sections = [report.Section("Comparison", "One column per design.", [comparison], [figure])]
    for row, layout in zip(rows, layouts, strict=True):
        table = report.Table(
            f"Sensitivity ranking, {row['layout']}",
            ["tolerance", "+- value", "unit", "worst change"],
            [
                [i["name"], *display_value(layout, i["name"], i["value"]), i["change"] * NM]
                for i in row["ranking"]
            ],
            ["", "", "", "nm"],
        )
        sections.append(report.Section(f"{row['layout']} layout", "", [table]))
    summary = (
        "Trade study of the layouts of one telescope: each column is a design file. The "
        "criterion is the wavefront sensor's own retrieval error, in nanometres, measuring "
        "0.04 waves RMS each of astigmatism and coma; C_A and the "
        "relative SNR say how much reference light reaches the fringes; the bandwidth limit "
        "is the spectral width at which the error grows by half."
    )
    inputs = "\n\n".join(f"# ---- {d} ----\n{Path(d).read_text()}" for d in designs)
    return report.write_report(
        out,
        "tiwfs trade study",
        summary,
        sections,
        inputs,
        ", ".join(map(str, designs)),
        None,
        {"layouts": rows},
        seed_text=UNSEEDED_TEXT,
    ), rows
