"""Compensators solved per Monte Carlo trial: delay-line re-zero, refocus and re-pointing.

Each takes a layout and returns a new one with the compensating setting or degree of
freedom solved from ray data only (no frame is made): what an instrument's alignment
procedure does before the sensor is used.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from configurations.layout import Layout
from optics import zernike
from optics.raytrace.wavefront import launch

#: Degrees of freedom that steer the reference image, per layout kind.
POINTING = {
    "fizeau": ("fold_tilt_x", "fold_tilt_y"),
    "intermediate": ("fold_tilt_x", "fold_tilt_y"),
    "michelson": ("periscope_tilt_x", "periscope_tilt_y"),
}
NAMES = ("delay", "focus", "pointing")


def rezero_delay(layout: Layout) -> Layout:
    """Set the path actuator to the step-rounded setting that zeroes the OPD between arms."""
    zeroing = layout.zeroing_setting()
    return layout.with_settings(**{zeroing["name"]: zeroing["setting"]})


def _defocus(layout: Layout, n: int = 24) -> float:
    """Noll Z4 of the main arm (metres) on a coarse grid: what refocusing nulls."""
    arms = layout.arms
    radius = arms.geometry.pupil_radius
    coordinates = (np.arange(n) - n // 2) * (2 * radius / (n - 2))
    x, y = np.meshgrid(coordinates, coordinates)
    values, valid = arms.main_map(x, y)
    mask = valid & (x**2 + y**2 <= radius**2)
    return float(zernike.fit(values, mask, x, y, radius, [1, 4])[1])


def refocus(layout: Layout, step: float = 1e-5) -> Layout:
    """Move the image plane (``focus``) to null the main arm's defocus (two secant steps)."""
    focus = layout.dof("focus")
    for _ in range(2):
        here = _defocus(layout.perturbed(focus=focus))
        slope = (_defocus(layout.perturbed(focus=focus + step)) - here) / step
        focus -= here / slope
    return layout.perturbed(focus=focus)


def _reference_miss(layout: Layout) -> np.ndarray:
    """Reference chief ray's landing minus the main image point, ``(x, y)`` metres."""
    arms = layout.arms
    cx, cy = arms.reference_center
    chief = launch(arms.reference, np.full(1, cx), np.full(1, cy), apertures=False)
    landing = arms.reference.frames[-1].to_global(tuple(c[0] for c in chief.position))
    return np.array(landing[:2]) - arms.image_point[:2]


def repoint(layout: Layout, step: float = 1e-6) -> Layout:
    """Steer the reference image onto the main one with the layout's pointing tilts (Newton)."""
    names = POINTING[layout.KIND]
    tilt = np.array([layout.dof(name) for name in names])
    for _ in range(2):
        here = _reference_miss(layout.perturbed(**dict(zip(names, tilt, strict=True))))
        jacobian = np.column_stack([
            (_reference_miss(layout.perturbed(**dict(zip(names, tilt + step * e, strict=True))))
             - here) / step
            for e in np.eye(2)
        ])  # fmt: skip
        tilt = tilt - np.linalg.solve(jacobian, here)
    return layout.perturbed(**{name: float(t) for name, t in zip(names, tilt, strict=True)})


def compensate(layout: Layout, which: Sequence[str]) -> Layout:
    """Apply the named compensators in the order an alignment would: focus, pointing, delay."""
    unknown = sorted(set(which) - set(NAMES))
    if unknown:
        raise ValueError(f"unknown compensator(s) {unknown}; known: {', '.join(NAMES)}")
    if "focus" in which:
        layout = refocus(layout)
    if "pointing" in which:
        layout = repoint(layout)
    if "delay" in which:
        layout = rezero_delay(layout)
    return layout
