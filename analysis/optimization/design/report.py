"""The reports of the design studies: before/after OPD maps of a layout or prescription
study (:func:`write_maps_report`), and the reference lens's tables and maps across the band
(:func:`lens_summary`, :func:`lens_sections`), through the shared writer of
:mod:`tiwfs.analysis.optimization.solver.report`.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from tiwfs.analysis.optimization.design.study import DesignStudy
from tiwfs.analysis.optimization.solver.models import ArmModel
from tiwfs.analysis.optimization.solver.outcome import OptimizationOutcome
from tiwfs.analysis.optimization.solver.report import nm_text, opd_rows, write_outcome_report
from tiwfs.analysis.reporting.canvas import agg_figure
from tiwfs.analysis.reporting.report import Figure, Section, Table
from tiwfs.optics.pupil import zernike
from tiwfs.optics.raytrace.wavefront import pupil_map

#: Field points shown in the report's maps (the first ones of the study).
SHOWN_FIELDS = 3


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
    wavelength = f"{spec.wavelengths[0] * 1e9:.1f} nm"
    figure = agg_figure(figsize=(3.4 * len(fields) + 1.2, 6.2), layout="constrained")
    rows = []
    for row, p in enumerate(points):
        system = model.numeric(p)
        pupils = [pupil_map(system, 64, field=f, wavelength=spec.wavelengths[0]) for f in fields]
        state = "start" if row == 0 else "optimum"
        maps = []
        for pupil, label in zip(pupils, field_labels(fields), strict=True):
            opd = without_modes(pupil, modes) * 1e9
            title = f"{state}, field {label}\n{wavelength}, RMS {rms_text(opd, pupil.mask)}"
            maps.append((opd, pupil.mask, title))
        rows.append(maps)
    opd_rows(figure, rows)
    return figure


def rms_text(opd_nm: np.ndarray, mask: np.ndarray) -> str:
    """The RMS of a map in nm over its pupil, as a title shows it (:func:`nm_text`)."""
    return nm_text(float(np.sqrt(np.mean(opd_nm[mask] ** 2))))


def maps_caption(spec: DesignStudy, start: str) -> str:
    """The maps figure's caption: rows, columns and the modes fitted out."""
    names = {1: "piston", 2: "tilt x", 3: "tilt y", 4: "focus"}
    removed = ", ".join(names.get(j, f"Z{j}") for j in shown_modes(spec))
    return (
        f"Top row: {start}; bottom row: the optimum; columns: the study's first field points "
        f"at its first wavelength. OPD in nm with {removed} fitted out (what the objective "
        "sees), on each row's own colour scale."
    )


def lens_summary(spec: DesignStudy, outcome: OptimizationOutcome) -> str:
    """The reference-lens report's one-paragraph summary: the band, the glass pair, the RMS
    WFE at the start and the optimum, and the dispersion left between the arms."""
    band = f"{spec.wavelengths[0] * 1e9:.0f}-{spec.wavelengths[-1] * 1e9:.0f} nm"
    after = outcome.extra["dispersion_after"]
    what = (
        "the sensor's retrieval error through it (the Fourier engine's response to its Noll modes)"
        if spec.objective.name == "retrieval_error"
        else "its polychromatic RMS WFE"
    )
    return (
        f"The intermediate layout's reference lens was re-optimised for {what} over {band} "
        f"({len(spec.wavelengths)} wavelengths), glass pair "
        f"{outcome.extra['glass_pair']}. {spec.objective.name}: "
        f"{outcome.objective_initial * 1e9:.2f} nm at "
        f"the start, {outcome.objective_final * 1e9:.3f} nm at the optimum. The OPD between "
        f"the arms still varies by {after['opd_ptv'] * 1e6:.1f} um across the band (glass "
        f"dispersion): with the delay line zeroing the phase at the centre the fringe "
        f"visibility is {after['visibility_phase_zero']:.4f}; set "
        f"{(after['delay_best'] - after['delay_phase_zero']) * 1e6:+.2f} um further (the "
        f"group delay), it is {after['visibility_best']:.4f}."
    )


def lens_sections(
    spec: DesignStudy, model: ArmModel, final: np.ndarray, extra: dict, before
) -> list:
    """The reference-lens report's section: the arm's RMS WFE by wavelength and the
    dispersion between the arms before and after (``extra``: the outcome's), and the lens's
    OPD maps (``before``: the design's lens system, ``final``: the optimum's variables)."""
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
        lens_maps_figure([before, model.numeric(final)], spec.wavelengths),
        "Top row: the design's lens as given; bottom row: the optimised one; columns: the "
        "band's first, centre and last wavelength. OPD in nm about the reference sphere "
        "centred on the image point (piston included); each map has its own colour scale and "
        "colour bar (the maps differ by orders across the band), its RMS in its title.",
    )
    text = (
        f"Re-trace of the optimum by the numpy engine: objective "
        f"{extra['objective_retraced_numpy']:.9e} m (relative difference "
        f"{extra['retrace_relative_difference']:.1e})."
    )
    return [Section("The lens across the band", text, [table, dispersion], [maps])]


def lens_maps_figure(systems, wavelengths):
    """OPD maps of two lens systems (before, after) at three wavelengths of the band."""
    figure = agg_figure(figsize=(10, 6.2), layout="constrained")
    picks = [wavelengths[0], wavelengths[len(wavelengths) // 2], wavelengths[-1]]
    rows = []
    for row, system in enumerate(systems):
        label = "as designed" if row == 0 else "optimised"
        maps = [pupil_map(system, 64, wavelength=w) for w in picks]
        rows.append([(m.opd * 1e9, m.mask,
                      f"{label}, {w * 1e9:.0f} nm\nRMS {rms_text(m.opd * 1e9, m.mask)}")
                     for w, m in zip(picks, maps, strict=True)])  # fmt: skip
    opd_rows(figure, rows, per_panel=True)
    return figure
