"""Problem 3 of issue 12: realigning the Fizeau layout's M2 from the sensor's own measurement.

The loop an instrument would run, in simulation:

1. **Measure** (:class:`~tiwfs.analysis.optimization.realign.measurement.Sensor`): the
   misaligned layout, re-pointed and delay-re-zeroed by its own actuators, is traced, its
   frame simulated, retrieved from the frame alone and Zernike terms fitted to the map.
2. **Solve** (:class:`Realigner`): the M2 motions ``p`` whose traced main-arm terms equal the
   measured ones, ``min sum_j (Z_j(p) - z_j)^2 + lambda sum_k (p_k / s_k)^2``, by IPOPT with
   the exact Jacobian of the symbolic trace
   (:func:`~tiwfs.analysis.optimization.solver.models.layout_arm`).
   Only the terms M2 makes on axis are nulled (focus and coma, Noll 4, 7, 8); decenter and
   tilt make the same coma (the coma-free pivot), so the small ``lambda`` picks the smallest
   motions in units of the tolerances ``s``.
3. **Apply** ``-p`` and measure again, a few times (closed loop).

The residual is the traced main arm's RMS WFE (piston and tilt removed) after the last
correction: the truth, used only to judge
(:func:`~tiwfs.analysis.optimization.realign.measurement.residual_wfe`).
:func:`~tiwfs.analysis.optimization.realign.run.run_study` is the ``kind = "realign"`` entry
of ``tiwfs optimize`` (its study file is read by
:mod:`tiwfs.analysis.optimization.realign.study`).
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field

import numpy as np

from tiwfs.analysis.optimization.realign.measurement import (
    NULLED,
    Measurement,
    Sensor,
    residual_wfe,
)
from tiwfs.analysis.optimization.solver.models import layout_arm
from tiwfs.analysis.optimization.solver.problem import DesignProblem, Variable
from tiwfs.configurations.layout import Layout

#: The M2 motions the loop commands (the Fizeau registry's names).
M2_MOTIONS = ("m2_decenter_x", "m2_decenter_y", "m2_tilt_x", "m2_tilt_y", "m2_despace")


class Realigner:
    """The M2 motions that reproduce measured terms, by IPOPT on the symbolic trace.

    Parameters
    ----------
    nominal : Layout
        The aligned design (the model is traced about it).
    scales : mapping of str to float
        Each motion's scale (SI): its 3-sigma tolerance; the bounds are ``+-bound`` scales.
    nulled : sequence of int
        Noll terms matched.
    regularization : float
        ``lambda``, in nm^2 per scale^2.
    bound : float
        Bounds of each motion, in scales.
    n : int
        Pupil grid of the symbolic trace.
    """

    def __init__(
        self,
        nominal: Layout,
        scales: Mapping[str, float],
        nulled: Sequence[int] = NULLED,
        regularization: float = 1e-2,
        bound: float = 4.0,
        n: int = 24,
    ) -> None:
        self.names = tuple(scales)
        self.scales = np.array([scales[k] for k in self.names])
        self.nulled = tuple(nulled)
        self.regularization = regularization
        self.bound = bound
        self.arm = layout_arm(nominal, "main", self.names, n=n)
        self.terms = self.arm.zernike_function(self.nulled)

    def problem(self, measured: np.ndarray):
        """The IPOPT problem for one measurement (a ``DesignProblem``)."""
        import casadi

        design = DesignProblem([Variable(k, 0.0, -self.bound * s, self.bound * s, unit)
                                for k, s, unit in zip(self.names, self.scales, self._units(),
                                                      strict=True)])  # fmt: skip
        misfit = (self.terms(design.p) - np.reshape(measured, (-1, 1))) / 1e-9
        penalty = casadi.sumsqr(design.p / self.scales)
        design.minimize(casadi.sumsqr(misfit) + self.regularization * penalty, "misfit", "nm^2")
        return design

    def _units(self) -> list[str]:
        return ["rad" if "tilt" in name else "m" for name in self.names]

    def estimate(self, measured: np.ndarray):
        """The motions (SI, in :attr:`names` order) whose terms match ``measured``, and the
        solve's ``OptimizationOutcome``."""
        # The objective is relative to its value at zero motion; below 1e-6 of it the
        # iterates only move in the last digits (1e-9 runs to the iteration limit there).
        outcome = self.problem(measured).solve(tolerance=1e-6, max_iterations=100)
        return np.array([outcome.variables[k]["final"] for k in self.names]), outcome


@dataclass
class Step:
    """One pass of the loop: what was measured, commanded and left (``layout``: the
    instrument after the command, whose traced WFE is ``residual``)."""

    measured: np.ndarray
    command: np.ndarray
    residual: float
    outcome: object
    measurement: Measurement = field(repr=False)
    layout: Layout = field(repr=False)


def realign(
    nominal: Layout,
    perturbation: Mapping[str, float],
    sensor: Sensor,
    realigner: Realigner,
    iterations: int = 3,
    progress: Callable[[str], None] | None = None,
) -> list[Step]:
    """Measure, solve and apply ``iterations`` times, from ``nominal.perturbed(**perturbation)``.

    Returns one :class:`Step` per pass; ``command`` is the total M2 motion commanded so far
    (SI, :attr:`Realigner.names` order) and ``residual`` the traced WFE after it.
    """
    command = np.zeros(len(realigner.names))
    current = corrected(nominal, perturbation, realigner.names, command)
    steps = []
    for k in range(iterations):
        measurement = sensor.measure(current)
        measured = measurement.nulled(realigner.nulled)
        estimate, outcome = realigner.estimate(measured)
        command = command - estimate
        # The next pass measures the instrument this one leaves.
        current = corrected(nominal, perturbation, realigner.names, command)
        steps.append(Step(measured, command.copy(), residual_wfe(current), outcome, measurement,
                          current))  # fmt: skip
        if progress is not None:
            progress(f"pass {k + 1}: measured |Z4, Z7, Z8| {np.linalg.norm(measured) * 1e9:.3f}"
                     f" nm, residual WFE {steps[-1].residual * 1e9:.3f} nm RMS "
                     f"({outcome.solver_status}, {outcome.iterations} iterations)")  # fmt: skip
    return steps


def corrected(
    nominal: Layout, perturbation: Mapping[str, float], names: Sequence[str], command
) -> Layout:
    """The perturbed layout with ``command`` (SI, ``names`` order) added to its M2."""
    values = dict(perturbation)
    for name, value in zip(names, command, strict=True):
        values[name] = values.get(name, 0.0) + float(value)
    return nominal.perturbed(**values)
