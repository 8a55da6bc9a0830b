"""Compensators solved per Monte Carlo trial: delay-line re-zero, refocus and re-pointing.

These are the instrument's own actuators: the path actuator (:meth:`Layout.actuator`), the
detector's ``focus`` and the layout's two pointing tilts (:attr:`Layout.POINTING`).  Each
function takes a layout and returns a new one with the compensating setting or degree of
freedom solved from ray data only (no frame is made): what an instrument's alignment
procedure does before the sensor is used.  Only :mod:`tiwfs.optics` is used below the
layouts, so a tolerance trial runs analysis -> configurations -> optics.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence

import numpy as np

from tiwfs.configurations.layout import Layout
from tiwfs.optics.pupil import zernike
from tiwfs.optics.pupil.grid import PupilGrid

NAMES = ("delay", "focus", "pointing")

#: Finite-difference step of each compensator's variable: focus and delay in metres of
#: detector shift and optical delay, pointing in radians of tilt.
STEPS = {"focus": 1e-5, "pointing": 1e-6, "delay": 1e-8}


def _checked(which: Sequence[str]) -> tuple[str, ...]:
    """The named compensators in :data:`NAMES` order; unknown names raise, naming them."""
    unknown = sorted(set(which) - set(NAMES))
    if unknown:
        raise ValueError(f"unknown compensator(s) {unknown}; known: {', '.join(NAMES)}")
    return tuple(name for name in NAMES if name in which)


def null_by_newton(
    residual: Callable[[np.ndarray], np.ndarray], start: np.ndarray, step: float, iterations: int
) -> np.ndarray:
    """Newton's method on ``residual(variables) = 0`` with a forward-difference Jacobian.

    Parameters
    ----------
    residual : callable
        Maps ``n`` variables to ``n`` residuals.
    start : ndarray
        The first guess.
    step : float
        Finite-difference step of every variable.
    iterations : int
        Newton steps taken (no convergence test: the callers' residuals are nearly linear).

    Returns
    -------
    ndarray
        The variables after the last step.
    """
    variables = np.asarray(start, dtype=float)
    for _ in range(iterations):
        here = residual(variables)
        jacobian = np.column_stack(
            [(residual(variables + step * e) - here) / step for e in np.eye(len(variables))]
        )
        variables = variables - np.linalg.solve(jacobian, here)
    return variables


def rezero_delay(layout: Layout) -> Layout:
    """Set the path actuator to the step-rounded setting that zeroes the OPD between arms."""
    zeroing = layout.zeroing_setting()
    return layout.with_settings(**{zeroing["name"]: zeroing["setting"]})


def _defocus(layout: Layout, n: int = 24) -> float:
    """Noll Z4 of the main arm (metres) on a coarse grid: what refocusing nulls."""
    arms = layout.arms
    radius = arms.geometry.pupil_radius
    x, y = PupilGrid(n, 2 * radius / (n - 2)).mesh()
    values, valid = arms.main_map(x, y)
    mask = valid & (x**2 + y**2 <= radius**2)
    return float(zernike.fit(values, mask, x, y, radius, [1, 4])[1])


def refocus(layout: Layout, step: float = STEPS["focus"]) -> Layout:
    """Move the image plane (``focus``) to null the main arm's defocus (a secant step)."""
    # Defocus is linear in the image-plane shift to far better than the retrieval's accuracy
    # over the tolerance range, so one secant step suffices.
    focus = layout.dof("focus")
    here = _defocus(layout)
    slope = (_defocus(layout.perturbed(focus=focus + step)) - here) / step
    return layout.perturbed(focus=focus - here / slope)


def repoint(layout: Layout, step: float = STEPS["pointing"], iterations: int = 1) -> Layout:
    """Steer the reference image onto the main one with the layout's pointing tilts (Newton).

    The landing point is linear in small pointing tilts, so one step (the default) leaves a
    residual second order in the error; more ``iterations`` refine it.
    """
    names = layout.POINTING

    def miss(tilt: np.ndarray) -> np.ndarray:
        return layout.perturbed(**dict(zip(names, tilt, strict=True))).arms.reference_miss()

    start = np.array([layout.dof(name) for name in names])
    tilt = null_by_newton(miss, start, step, iterations)
    return layout.perturbed(**{name: float(t) for name, t in zip(names, tilt, strict=True)})


def compensate(layout: Layout, which: Sequence[str]) -> Layout:
    """Apply the named compensators in the order an alignment would: focus, pointing, delay."""
    which = _checked(which)
    if "focus" in which:
        layout = refocus(layout)
    if "pointing" in which:
        layout = repoint(layout)
    if "delay" in which:
        layout = rezero_delay(layout)
    return layout


def measure(layout: Layout, which: Sequence[str]) -> np.ndarray:
    """What the compensators null: defocus, reference landing offset, OPD between arms.

    Metres: the main arm's Noll Z4, then the reference image's ``(x, y)`` miss of the main
    one, then the OPD between the arms, for those of ``which`` named (in that order).
    """
    values = []
    if "focus" in which:
        values.append(_defocus(layout))
    if "pointing" in which:
        values.extend(layout.arms.reference_miss())
    if "delay" in which:
        values.append(layout.arms.opd_between_arms)
    return np.array(values)


def _knobs(layout: Layout, which: Sequence[str]) -> list[tuple[str, str, float]]:
    """``(kind, name, step)`` of each compensating variable: a degree of freedom or a setting."""
    knobs = []
    if "focus" in which:
        knobs.append(("dof", "focus", STEPS["focus"]))
    if "pointing" in which:
        knobs.extend(("dof", name, STEPS["pointing"]) for name in layout.POINTING)
    if "delay" in which:
        knobs.append(("setting", layout.actuator()[0], STEPS["delay"]))
    return knobs


def _moved(layout: Layout, knobs, values) -> Layout:
    """The layout with each knob moved by its value (degrees of freedom add, settings add)."""
    dofs = {n: layout.dof(n) + v for (kind, n, _), v in zip(knobs, values, strict=True)
            if kind == "dof"}  # fmt: skip
    settings = {n: getattr(layout, n) + v for (kind, n, _), v in zip(knobs, values, strict=True)
                if kind == "setting"}  # fmt: skip
    moved = layout.perturbed(**dofs) if dofs else layout
    return moved.with_settings(**settings) if settings else moved


class LinearCompensators:
    """Compensators solved in one linear step with the nominal design's response matrix.

    The response of defocus, reference landing and OPD between arms to the compensating
    variables (refocus, pointing tilts, delay setting) is measured once on the nominal layout
    by finite differences; each trial then measures its own errors once and moves every
    compensator at once: ``u = -J^-1 m``.  For the small errors of a tolerance run the
    residual is second order (see the tests); :func:`compensate` iterates exactly instead.
    The delay setting is rounded to the actuator step and clamped to its stroke.
    """

    def __init__(self, nominal: Layout, which: Sequence[str]) -> None:
        self.which = _checked(which)
        self.knobs = _knobs(nominal, self.which)
        base = measure(nominal, self.which)
        columns = []
        for k, (_, _, step) in enumerate(self.knobs):
            delta = np.zeros(len(self.knobs))
            delta[k] = step
            columns.append((measure(_moved(nominal, self.knobs, delta), self.which) - base) / step)
        self.response = np.column_stack(columns) if columns else np.zeros((0, 0))

    def apply(self, layout: Layout) -> Layout:
        """The layout with every compensator moved to null its measured errors."""
        if not self.knobs:
            return layout
        values = -np.linalg.solve(self.response, measure(layout, self.which))
        if "delay" in self.which:
            current = layout.actuator()[1]
            values[-1] = layout.reachable_setting(current + values[-1])[0] - current
        return _moved(layout, self.knobs, values)
