"""Phase shifting and deconvolution together: rim-free retrieval at baselines down to R + r.

Phase shifting (:mod:`optics.phase_shift`) cancels the central OTF term, so the crossed lobe
is clean for any ``B > R + r``, but it is still the lobe of eq. 15: the pupil field convolved
with the reference aperture, whose phase errs near the rim and the segment edges.  The
deconvolution (:mod:`optics.deconvolution`) removes that error when the lobe is clean.  This
retriever feeds the phase-shifted lobe to the deconvolution's solver: the frames and the known
geometry, support and steps are all it uses.

The Wiener weight is measured on the combined frame's OTF: with the central term and the
mirror lobe cancelled, the lobe's columns hold only noise away from the lobe's own rows.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from optics.deconvolution import DeconvolvingRetriever
from optics.frame import Frame
from optics.phase_shift import PhaseShiftingRetriever
from optics.retrieval import Retrieval, field_to_retrieval
from optics.sampling import Geometry, Sampling


class _PhaseShiftedLobeSolver(DeconvolvingRetriever):
    """The deconvolution's solver for a phase-shifted lobe: only ``B > R + r`` is needed."""

    check_geometry = staticmethod(PhaseShiftingRetriever.check_geometry)


#: Options that only the deconvolution's solver takes.
SOLVER_OPTIONS = frozenset(
    {
        "reference",
        "oversample",
        "regularization",
        "tolerance",
        "max_iterations",
        "reference_tilt",
        "fft_backend",
    }
)
#: Options that both the phase shifting and the solver take.
SHARED_OPTIONS = frozenset({"optical_axis", "support", "unwrap", "workers"})


class DeconvolvingPhaseShiftRetriever(PhaseShiftingRetriever):
    """Eq. 15 solved on the lobe of K phase-stepped frames (``method = "phase-shift-deconvolve"``).

    Parameters
    ----------
    geometry, sampling, steps
        As for :class:`~optics.phase_shift.PhaseShiftingRetriever` (``B > R + r``).
    **options
        ``optical_axis``, ``support``, ``unwrap``, ``workers``, ``normalise_flux``,
        ``max_condition`` and ``apodization`` as for
        :class:`~optics.phase_shift.PhaseShiftingRetriever`; ``reference``, ``oversample``,
        ``regularization``, ``tolerance``, ``max_iterations``, ``reference_tilt`` and
        ``fft_backend`` as for :class:`~optics.deconvolution.DeconvolvingRetriever`, with its
        defaults.  ``"auto"`` regularization measures the noise on the combined frame's OTF.
    """

    method = "phase-shift-deconvolve"
    #: The lobe is read on the solver's lag window (grey edges reach 2 pixels past R + r).
    cut_margin = DeconvolvingRetriever.cut_margin

    def __init__(
        self, geometry: Geometry, sampling: Sampling, steps: Sequence[float] | np.ndarray, **options
    ) -> None:
        solver_options = {name: options.pop(name) for name in SOLVER_OPTIONS & options.keys()}
        super().__init__(geometry, sampling, steps, **options)
        shared = {name: options[name] for name in SHARED_OPTIONS & options.keys()}
        self.solver = _PhaseShiftedLobeSolver(geometry, sampling, **shared, **solver_options)
        # Same geometry, sampling and margin: the lobe lands on the solver's own lag grid.
        assert np.array_equal(self.lag_x, self.solver.lag_x)
        assert np.array_equal(self.lag_y, self.solver.lag_y)
        # Noise-only rows of this spectrum's layout (the lobe's rows, lag_y modulo n).
        self.noise_rows = self.solver.rows_away_from(np.unique(self.otf_rows))

    def retrieve(self, frames: np.ndarray | Sequence[Frame | np.ndarray]) -> Retrieval:
        """Retrieve the WFE from a ``(K, n, n)`` cube or K frames, in step order."""
        spectrum = self.spectrum(frames)
        lobe = (spectrum[self.otf_rows] * self.ramp).astype(np.complex64)
        solver = self.solver
        if solver.regularization == "auto":
            # The combination is normalised to an OTF of 1 at the origin: unit total flux.
            tau = solver.wiener_weight(spectrum, 1.0, lobe, self.noise_rows)
        else:
            tau = float(solver.regularization)
        self.last_regularization = tau
        field, self.last_iterations = solver.solve_tilted(lobe, tau, solver.tilt_ramps)
        return field_to_retrieval(
            field,
            solver.mask,
            solver.x,
            solver.y,
            self.sampling.wavelength,
            self.method,
            self.unwrap,
        )
