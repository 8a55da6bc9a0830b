"""The sensor's own retrieval error as a reference-lens study's objective (``quantity =
"retrieval_error"``).

The Fourier engine's retrieved map is linear in a small reference-arm phase: over the
reference disk the lens' Noll modes ``a`` (defocus, spherical aberration and its second order
on the axis) reach the map as ``E = E_0 + L a``, so its error is
``|E|^2 ~ |E_0|^2 + a^T G a`` with ``G = L^T L`` (:func:`engine_response`: the engine run at
``+-A`` of each mode and of each pair, which cancels the cross term with ``E_0``).  The
weights differ by mode: on the intermediate layout at 650 nm defocus reaches the map with
0.060 of its RMS, spherical aberration with 0.031, so minimising the retrieval error is not
minimising the reference arm's RMS WFE.  :class:`RetrievalError` is the objective
``sqrt(mean over the study's wavelengths and fields of a^T G a)``, the reference arm's share
of the retrieval error, with ``a`` the lens' Noll coefficients (casadi, exact derivatives;
numpy re-trace through the ray engine).
"""

from __future__ import annotations

import itertools
from collections.abc import Sequence
from dataclasses import dataclass, replace
from typing import Any

import numpy as np

from tiwfs.analysis.optimization.solver.models import ArmModel
from tiwfs.optics.raytrace.wavefront import opd

#: Noll modes of a centred lens on the axis (rotationally symmetric, piston aside).
MODES = (4, 11, 22)
#: Mode amplitude of the engine's probes: small against a wave (linear), large against E_0.
PROBE = 20e-9


def engine_response(layout, modes: Sequence[int] = MODES, amplitude: float = PROBE) -> np.ndarray:
    """``G`` (dimensionless): the Fourier engine's retrieval error from the reference arm's
    Noll ``modes``, ``|E|^2 - |E_0|^2 = a^T G a``, measured on ``layout`` (noiseless,
    monochromatic, the plain method; ``Settings(n=512, pupil_samples=64)``)."""
    from tiwfs.analysis.tolerancing.criterion import Evaluator, Settings

    settings = Settings(n=512, pupil_samples=64, method="plain")

    def square(terms: dict) -> float:
        seen = Evaluator(layout, replace(settings, reference_arm_aberration=terms))
        return seen.evaluate(layout)["rms"] ** 2

    base = square({})

    def paired(terms: dict) -> float:  # +-A: the cross term with E_0 cancels
        opposite = {j: -v for j, v in terms.items()}
        return (square(terms) + square(opposite) - 2 * base) / (2 * amplitude**2)

    response = np.diag([paired({j: amplitude}) for j in modes])
    for (i, a), (k, b) in itertools.combinations(enumerate(modes), 2):
        both = paired({a: amplitude, b: amplitude})
        response[i, k] = response[k, i] = (both - response[i, i] - response[k, k]) / 2
    return response


@dataclass(frozen=True)
class RetrievalError:
    """The objective ``sqrt(mean_k a_k^T G a_k)`` over the grid's cases ``k`` (metres).

    ``response`` is ``G`` (:func:`engine_response`), ``modes`` its Noll modes.
    """

    response: np.ndarray
    modes: tuple[int, ...] = MODES
    name: str = "retrieval_error"
    unit: str = "m"
    removed: tuple[int, ...] = (1,)

    @property
    def _factor(self) -> np.ndarray:
        """``C`` with ``C^T C = G`` (negative eigenvalues, from the probes' nonlinearity,
        clipped), times ``sqrt(len(modes))`` so that an RMS over ``C a`` is the objective."""
        values, vectors = np.linalg.eigh(np.asarray(self.response, dtype=float))
        return np.sqrt(np.clip(values, 0.0, None) * len(self.modes))[:, None] * vectors.T

    def residuals(self, model: ArmModel, p: Any) -> Any:
        """``C a`` for each case (modes x cases): the objective's least-squares form (``a``
        fitted with piston, which is then dropped: the map's mean is no mode of the lens)."""
        import casadi

        terms = model.zernike(p, [1, *self.modes])[1:, :]
        return casadi.mtimes(casadi.DM(self._factor), terms)

    def expression(self, model: ArmModel, p: Any) -> Any:
        """The objective as a casadi expression of ``p``."""
        import casadi

        residuals = self.residuals(model, p)
        return casadi.sqrt(casadi.sumsqr(residuals) / residuals.numel())

    def value(self, model: ArmModel, p: Sequence[float]) -> float:
        """The objective at numbers ``p``, the Noll coefficients fitted to the numpy engine's
        OPD maps (:func:`~tiwfs.optics.raytrace.wavefront.opd`) over the same samples."""
        system = model.numeric(p)
        samples = model.grid.samples
        x, y = samples.points()
        basis = samples.basis([1, *self.modes])
        terms = np.column_stack([
            np.linalg.lstsq(basis, opd(system, x + samples.center[0], y + samples.center[1],
                                       f, w)[0], rcond=None)[0][1:]
            for w, f in model.grid.cases
        ])  # fmt: skip
        return float(np.sqrt(np.mean(np.square(self._factor @ terms))))
