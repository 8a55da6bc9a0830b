"""Problem 1: the intermediate layout's telephoto reference lens made achromatic.

The reference beam crosses the lens on its axis, collimated, after flat folds that add no
aberration; the reference arm's WFE is therefore the lens' own, about a sphere centred on
the main image point, where the lens' last thickness puts its image.  The lens is optimised
alone (:func:`lens_system`: its surfaces, an image surface, the reference pupil), and the
result goes back into the design file as ``[[telephoto.surface]]`` tables
(:func:`design_text`), where ``tiwfs layout`` traces the whole arm again.

:func:`predesign` gives each glass pair its first-order start: a thin separated achromat with
the telescope's focal length (``sum h_i^2 phi_i / V_i = 0`` over the band, the front group's
power kept), so that every pair starts near its own solution.  :func:`dispersion` measures
what glass cannot remove: the OPD between the arms across the band and the fringe
visibility it leaves, with the delay line zeroing the phase at the centre wavelength or set
for the best visibility.
"""

from __future__ import annotations

import re
from collections.abc import Sequence
from dataclasses import replace

import numpy as np

from tiwfs.configurations.intermediate import IntermediateLayout
from tiwfs.optics.raytrace.materials import Medium, glass
from tiwfs.optics.raytrace.paraxial import first_order
from tiwfs.optics.raytrace.prescription_export import element_lines
from tiwfs.optics.raytrace.surfaces import Shape
from tiwfs.optics.raytrace.system import OpticalSystem, Surface


def lens_surfaces(layout: IntermediateLayout) -> list[Surface]:
    """The reference lens of a layout as built (solved at its design wavelength)."""
    focal = first_order(layout.arms.main, layout.wavelength).efl
    design = layout.design_wavelength or layout.wavelength
    return layout.telephoto.solve(focal, layout.reference_radius * 1.05, design)


def lens_system(surfaces: Sequence[Surface], radius: float, wavelength: float) -> OpticalSystem:
    """The lens alone, on axis, with the reference pupil (radius ``radius``) and an image
    surface at the last thickness."""
    return OpticalSystem((*surfaces, Surface(name="image")), 2 * radius, (wavelength,))


def abbe(medium: Medium, band: Sequence[float]) -> float:
    """Abbe number over a band: ``(n(centre) - 1) / (n(first) - n(last))``."""
    first, centre, last = (float(medium.index(w)) for w in (band[0], np.mean(band), band[-1]))
    return (centre - 1.0) / (first - last)


def predesign(
    surfaces: Sequence[Surface],
    pair: tuple[str, str],
    focal_length: float,
    band: Sequence[float],
    wavelength: float,
) -> list[Surface]:
    """A two-singlet lens re-glassed with ``pair`` and re-powered as a thin separated achromat.

    With groups of powers ``phi_1`` (kept from ``surfaces``) and ``phi_2`` at separation
    ``d``, the marginal-ray height ratio is ``k = 1 - d phi_1``, the power
    ``phi = phi_1 + k phi_2`` and the primary colour ``phi_1 / V_1 + k^2 phi_2 / V_2``; both
    conditions (``phi = 1 / F``, no colour) give ``k = V_2 / (V_1 (1 - 1 / (F phi_1)))``.
    Both groups are plano (curved front), and the back distance is the thin-lens BFL ``F k``.

    Raises
    ------
    ValueError
        If the lens is not two singlets (4 surfaces) or the pair has no such solution.
    """
    if len(surfaces) != 4:
        raise ValueError(f"the achromat predesign needs a two-singlet lens, got {len(surfaces)}")
    front, rear = glass(pair[0]), glass(pair[1])
    n1 = float(surfaces[0].medium.index(wavelength))
    phi1 = (n1 - 1.0) * (float(surfaces[0].shape.curvature) - float(surfaces[1].shape.curvature))
    k = abbe(rear, band) / (abbe(front, band) * (1.0 - 1.0 / (focal_length * phi1)))
    if not 0 < k < 1:
        raise ValueError(f"glass pair {pair}: no separated achromat (height ratio {k:.3g})")
    phi2 = -phi1 * abbe(rear, band) / (k * k * abbe(front, band))
    separation = (1.0 - k) / phi1
    curvatures = (
        phi1 / (float(front.index(wavelength)) - 1.0),
        phi2 / (float(rear.index(wavelength)) - 1.0),
    )
    return [
        replace(surfaces[0], shape=Shape(curvatures[0]), medium=front),
        replace(surfaces[1], shape=Shape(), thickness=separation),
        replace(surfaces[2], shape=Shape(curvatures[1]), medium=rear),
        replace(surfaces[3], shape=Shape(), thickness=focal_length * k),
    ]


#: The ``[telephoto]`` keys a prescription lens keeps.
KEPT = ("lens_transmission", "periscope_lead")


def design_text(original: str, surfaces: Sequence[Surface]) -> str:
    """``original`` design-file text with its ``[telephoto]`` lens given as surface tables.

    The table's other keys (``lens_transmission``, ``periscope_lead``) are kept; the
    focal-length keys, which the prescription replaces, and any old surface tables go.
    """
    lines = original.splitlines()
    header = re.compile(r"^\s*\[\[?\s*([\w.]+)\s*\]\]?")
    kept, table = [], None
    for line in lines:
        match = header.match(line)
        if match:
            table = match.group(1)
        key = re.match(r"^\s*([\w\"]+)\s*=", line)
        if table == "telephoto.surface" or (
            table == "telephoto" and key and key.group(1) not in KEPT
        ):
            continue
        kept.append(line)
    if not any(header.match(line) and line.strip() == "[telephoto]" for line in kept):
        kept += ["", "[telephoto]"]
    text = "\n".join(kept).rstrip() + "\n"
    for number, surface in enumerate(surfaces, start=1):
        tables = element_lines(replace(surface, aperture=None, stop=False), number)
        text += "\n[[telephoto.surface]]\n" + "\n".join(tables) + "\n"
    return text


def dispersion(layout: IntermediateLayout, band: Sequence[float], samples: int = 21) -> dict:
    """OPD between the arms across ``band`` and the fringe visibility it leaves.

    The layout is the built instrument seen at each wavelength (``at_wavelength``: the path
    balance of its design wavelength kept), so the OPD is the reference arm's dispersion
    against the all-reflective main arm.  The visibility of a flat band is
    ``|mean exp(2 pi i (OPD(lambda) + delay) / lambda)|``: with the delay that zeroes the
    phase at the centre wavelength (what ``zeroing_setting`` does) and with the delay that
    maximises it (the glass' group delay, which the delay line has to add).

    Returns
    -------
    dict
        ``wavelengths``, ``opd`` (m), ``opd_ptv`` (m), ``delay_phase_zero`` and
        ``visibility_phase_zero``, ``delay_best`` and ``visibility_best`` (m, 1).
    """
    lam = np.linspace(band[0], band[-1], samples)
    values = np.array([layout.at_wavelength(float(w)).arms.opd_between_arms for w in lam])
    centre = int(np.argmin(np.abs(lam - np.mean(band))))

    def visibility(delay: float) -> float:
        return float(np.abs(np.mean(np.exp(2j * np.pi * (values + delay) / lam))))

    phase_zero = -float(values[centre])
    # The best delay lies within a few band-averaged coherence lengths of the group delay:
    # scan finely around the phase-zero setting.
    span = 20 * float(np.mean(band)) ** 2 / (band[-1] - band[0])
    delays = phase_zero + np.linspace(-span, span, 4001)
    best = float(delays[np.argmax([visibility(d) for d in delays])])
    return {
        "wavelengths": lam.tolist(),
        "opd": values.tolist(),
        "opd_ptv": float(values.max() - values.min()),
        "delay_phase_zero": phase_zero,
        "visibility_phase_zero": visibility(phase_zero),
        "delay_best": best,
        "visibility_best": visibility(best),
    }
