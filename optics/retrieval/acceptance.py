"""The deconvolution's acceptance guard: whether a deconvolved map may replace the plain one.

:class:`AcceptanceGuard` is the part of
:class:`~tiwfs.optics.retrieval.deconvolution.DeconvolutionSolver` that judges its last
solution from the data alone: its misfit (the part of its data residual the frame's noise does
not explain), the phase error that misfit predicts, and its differences from the plain
estimate over the support and inside ``R - r`` (docs/methods.md §2.5).  The host class provides
``model``, ``mask``, ``inner`` and the ``last_*`` residuals of its last solution.
"""

from __future__ import annotations

import math

import numpy as np

from tiwfs.optics.retrieval.instrument_model import phase_differences


class AcceptanceGuard:
    """The guard (module docstring); a base of
    :class:`~tiwfs.optics.retrieval.deconvolution.DeconvolutionSolver`."""

    #: The guard (:meth:`distrust`): waves of phase error per unit of relative data residual
    #: left by a model mismatch.  Measured 5 to 18 (reference 2 % too large and 0.2 pixel
    #: off; grey edges; finite detectors; the ray-traced Fizeau layout): the median.
    misfit_gain = 10.0
    #: Predicted errors (waves) below which plain's smaller error inside R - r cannot matter.
    inner_floor = 1e-3

    def _misfit(self) -> float:
        """The part of :attr:`last_fit_residual` the frame's noise does not explain."""
        return math.sqrt(max(self.last_fit_residual**2 - self.last_noise_residual**2, 0.0))

    def distrust(self) -> str | None:
        """Why the last :meth:`field` should not replace the plain estimate, or ``None``.

        The rule, from the data alone: the deconvolved field must fit the lobe better than
        the plain estimate does in the same model, and the phase error its misfit predicts
        must be smaller than its difference from the plain estimate, both over the support
        and, above :attr:`inner_floor`, inside ``R - r`` (:attr:`inner`, where plain is good:
        a gain on the rim must not cost accuracy there).  The misfit is the part of the
        relative residual the noise does not explain, ``sqrt(residual^2 - noise^2)``
        (the noise-only residual ``sqrt(noise power / lobe power)`` per lag sample; the
        residual is :attr:`last_fit_residual`, see :meth:`field`); a model
        that is not the instrument (a reference of another size or place, an aberrated
        reference arm) turns it into about ``misfit_gain`` times as many waves of error.
        Where that exceeds either difference (waves RMS) the plain estimate is the better bet.
        """
        residual, plain = self.last_residual, self.last_plain_residual
        if not residual < plain:
            return (
                f"it fits the data no better than the plain estimate (relative residual "
                f"{residual:.3g} >= {plain:.3g})"
            )
        misfit = self._misfit()
        predicted = self.misfit_gain * misfit
        inner = self.last_inner_difference if predicted > self.inner_floor else math.inf
        difference = min(self.last_difference, inner)
        if predicted > difference:
            return (
                f"its data misfit {misfit:.3g} predicts {predicted:.3g} waves RMS of error, more "
                f"than its {difference:.3g} waves of difference from the plain estimate (over "
                "the support or inside R - r): the model of the reference does not fit this "
                "frame; calibrate it (tiwfs.optics.retrieval.calibration.calibrate_reference)"
            )
        return None

    def _differences(self, field: np.ndarray, plain: np.ndarray) -> tuple[float, float]:
        """RMS phase differences (waves) of two fields on the current model's box over the
        support :attr:`mask` and over its :attr:`inner` region."""
        (oy, ox), (ny, nx) = self.model.origin, self.model.size
        box = (slice(oy, oy + ny), slice(ox, ox + nx))
        return phase_differences(field[:ny, :nx], plain[:ny, :nx], self.mask[box], self.inner[box])
