"""The text of a layout's summary, as ``tiwfs layout`` prints it.

:meth:`tiwfs.configurations.layout.Layout.summary` computes the figures (SI, JSON-ready); this
module only lays them out for a reader: lengths in metres, the WFE and its Zernike terms in
waves, for display only.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

from tiwfs.optics.raytrace.report import format_zernike_terms

__all__ = ["format_layout_summary"]


def format_layout_summary(summary: Mapping[str, Any]) -> str:
    """The layout summary as text.

    Parameters
    ----------
    summary : mapping
        What :meth:`~tiwfs.configurations.layout.Layout.summary` returns: first-order data,
        radii and baseline, C_A, the OPD between arms with its zeroing setting, and per arm the
        RMS WFE and Zernike terms (metres); ``coupling_efficiency`` where the layout has one.

    Returns
    -------
    str
        One line per quantity, then per arm its RMS WFE, its piston and its other Zernike
        terms, in waves.  The piston (Z1) is the arm's mean path against the main arm's chief
        ray, so it is shown apart: of the reference arm, it is the OPD between the arms (tens
        of waves away from the design wavelength), not an aberration.
    """
    wavelength = summary["wavelength"]
    first = summary["main_first_order"]
    zeroing = summary["zeroing_setting"]
    lines = [
        f"{summary['layout']} layout at {wavelength * 1e9:.2f} nm",
        f"  main arm: EFL {first['efl']:.6g} m, BFL {first['bfl']:.6g} m, "
        f"f/{first['f_number']:.4g}",
        f"  R = {summary['pupil_radius']:.6g} m, r = {summary['reference_radius']:.6g} m, "
        f"B = {summary['baseline']:.6g} m",
        f"  C_A = {summary['amplitude_ratio']:.4f} ({summary['main_reflections']} mirrors in "
        f"the main arm, {summary['reference_reflections']} in the reference arm)",
        f"  OPD between arms {summary['opd_between_arms']:.4g} m (reference minus main "
        f"chief-ray path; the main arm adds a fixed {summary['path_balance']:.6g} m to balance)",
        f"  to zero it: {zeroing['name']} = {zeroing['setting']:.4g} m, leaving "
        f"{zeroing['residual']:.2g} m" + ("" if zeroing["in_range"] else "  OUT OF RANGE"),
    ]
    if "coupling_efficiency" in summary:
        lines.append(f"  fibre coupling efficiency {summary['coupling_efficiency']:.4f}")
    for arm in ("main", "reference"):
        stats = summary[arm]
        waves = {int(j): c / wavelength for j, c in stats["zernike"].items()}
        lines.append(
            f"  {arm} arm WFE: {stats['rms_wfe'] / wavelength:.5f} waves RMS, piston removed "
            f"({stats['rms_wfe_tilt_removed'] / wavelength:.5f} with tilt removed)"
        )
        if 1 in waves:
            lines.append(
                f"    piston Z1 {waves.pop(1):+.5f} waves (mean path against the main chief ray, "
                "not in the RMS)"
            )
        lines += format_zernike_terms(waves)
    return "\n".join(lines)
