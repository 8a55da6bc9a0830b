"""The deconvolution's solver of its normal equations: preconditioned conjugate gradients.

:class:`ConjugateGradients` is the part of
:class:`~tiwfs.optics.retrieval.deconvolution.DeconvolutionSolver` that solves
``P_S (|K|^2 + tau) P_S U = P_S A^H L`` for one kernel model
(:class:`~tiwfs.optics.retrieval.instrument_model.KernelModel`): the right-hand side, PCG
preconditioned by ``P_S / (|K|^2 + tau + floor)`` and warm-started from the plain estimate, and
its stopping rule, an estimate of the field's own error from the decay of the steps.  The host
class provides ``model``, ``max_iterations``, ``tolerance``, ``_place`` (a lobe on a padded
grid) and ``_plain`` (the plain estimate on a model's grid).
"""

from __future__ import annotations

import math
from collections import deque

import numpy as np

from tiwfs.optics.retrieval.instrument_model import KernelModel


def inner_product(a: np.ndarray, b: np.ndarray) -> float:
    """``Re <a, b>``: the real dot product of the interleaved (re, im) views."""
    return float(np.dot(a.view(np.float32).ravel(), b.view(np.float32).ravel()))


class ConjugateGradients:
    """PCG on the normal equations of eq. 15 (module docstring); a base of
    :class:`~tiwfs.optics.retrieval.deconvolution.DeconvolutionSolver`."""

    #: Floor added to the kernel's power spectrum (1 at zero frequency) in the preconditioner,
    #: so that its zeros do not blow up the frequencies the support constraint must fix.
    preconditioner_floor = 3e-2
    #: Iterations over which the decay rate of the PCG steps is measured (two halves compared):
    #: fewer let the steps' jitter fake a fast decay, more delay the stop.
    error_window = 6

    def normal_rhs(self, lobe: np.ndarray, model: KernelModel) -> np.ndarray:
        """``P_S A^H L``, the normal equations' right-hand side of a lobe in ``model`` (it
        does not depend on ``tau``)."""
        data = self._place(lobe, model.data_slices, model.filters.shape)
        return model.filters.apply(data, model.matched_response)

    def solve(
        self,
        lobe: np.ndarray,
        tau: float = 0.0,
        model: KernelModel | None = None,
        max_iterations: int | None = None,
        start: np.ndarray | None = None,
        rhs: np.ndarray | None = None,
    ) -> tuple[np.ndarray, int]:
        """PCG solution of the normal equations of eq. 15: the pupil field, iterations used.

        ``model`` defaults to the current :attr:`model`, ``max_iterations`` to the option's;
        the start is ``start`` (a field on the model's box of unknowns, e.g. the solution at
        a nearby ``tau``), else the plain estimate.  ``rhs``: the lobe's right-hand side
        :meth:`normal_rhs` in ``model`` where the caller solves the same lobe several times.

        Single precision throughout: its rounding (~1e-7) is far below the lambda/1000 goal.

        The stopping rule estimates the remaining error from the steps themselves.  Once PCG
        has settled on its slow modes the step norms ``s_k`` decay about geometrically, by a
        factor ``rho`` per iteration, and the error left is the sum of the steps to come,
        about ``s_k / (1 - rho)``.  ``rho`` is measured by comparing the squared steps of the
        two halves of the last ``error_window`` iterations, which smooths their jitter; a
        stalled solve (``rho >= 1``, e.g. at the single-precision floor) runs to
        ``max_iterations``.  The normal-equation residual is no such measure: on the paper's
        cases a residual of 1e-5 of the right-hand side meant lambda/2300 in one case and
        lambda/700 in another.
        """
        # P_S (|K|^2 + tau) P_S is one filter: tau U stays on the support.
        model = model or self.model
        cap = self.max_iterations if max_iterations is None else max_iterations
        plain_gain = model.gain + np.float32(tau)
        gain = model.filters.response(plain_gain)
        floor = np.float32(self.preconditioner_floor)
        inverse_gain = model.filters.response(1 / (plain_gain + floor))
        apply = model.filters.apply
        shape = model.filters.shape
        if rhs is None:
            rhs = self.normal_rhs(lobe, model)
        if start is None:
            field = self._plain(lobe, model)
        else:
            field = np.zeros(shape, dtype=np.complex64)
            field[: start.shape[0], : start.shape[1]] = start
            field *= model.unknown
        residual = rhs - apply(field, gain)
        preconditioned = apply(residual, inverse_gain)
        direction = preconditioned.copy()
        rz = inner_product(residual, preconditioned)
        half = self.error_window // 2
        steps = deque(maxlen=2 * half)  # squared step norms ||step * direction||^2
        scratch = np.empty_like(field)  # the scaled updates, without a temporary per update
        iterations = 0
        # rz = 0 only for an exact solution (e.g. an empty lobe): nothing left to do.
        while iterations < cap and rz > 0:
            iterations += 1
            image = apply(direction, gain)
            step = rz / inner_product(direction, image)
            field += np.multiply(direction, step, out=scratch)
            residual -= np.multiply(image, step, out=scratch)
            steps.append(step * step * inner_product(direction, direction))
            if len(steps) == steps.maxlen and self._converged(steps, half, field):
                break
            preconditioned = apply(residual, inverse_gain)
            rz_next = inner_product(residual, preconditioned)
            direction *= rz_next / rz
            direction += preconditioned
            rz = rz_next
        ny, nx = model.size
        return field[:ny, :nx], iterations

    def _converged(self, steps: deque, half: int, field: np.ndarray) -> bool:
        """Whether the extrapolated error ``s / (1 - rho)`` is below ``tolerance * ||U||``."""
        history = list(steps)
        recent, older = sum(history[half:]), sum(history[:half])
        if recent <= 0:
            return True
        rho = (recent / older) ** (0.5 / half)
        if rho >= 1:
            return False
        error = math.sqrt(recent / half) / (1 - rho)
        return error <= self.tolerance * math.sqrt(inner_product(field, field))
