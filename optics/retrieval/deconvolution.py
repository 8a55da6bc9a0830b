"""Rim-free retrieval: solve eq. 15 for the pupil field instead of neglecting the convolution.

The crossed lobe is the discrete correlation of the main pupil field ``U`` with the reference
aperture ``k`` (eq. 15): ``L[m] = sum_n U[m + n] k[n]`` where ``n`` runs over the pupil-grid
pixels of the reference (centred on ``B``) and ``m`` over the OTF lags.  The plain method
(eq. 16) replaces ``k`` by a Dirac, which blurs the phase by ``r`` near the rim and the segment
edges.  Here ``U`` is found by support-constrained least squares,

    minimise  || W (A U - L) ||^2 + tau ||U||^2,   U = 0 outside the known main pupil support,

with ``A`` the correlation (FFT products on a small padded grid), ``W`` the ``R + r`` cut and
``tau`` an optional Tikhonov weight.  Outside the cut both the lobe and the true ``U * k`` are
zero, so the whole padded grid counts as data and ``A^H A`` is the circulant ``|K|^2``.
Preconditioned conjugate gradients on the normal equations ``P_S (|K|^2 + tau) P_S U =
P_S A^H L`` solve it, preconditioned by ``P_S / (|K|^2 + tau + floor)`` and warm-started from
the plain estimate; each iteration costs two FFT pairs on a grid of about ``2(R + r)`` pixels.
The iterations stop on an estimate of the field's own error, not on the residual: the slow
modes (frequencies near the kernel's spectral zeros, which only the support constraint fixes)
leave hardly any residual while they still carry most of the error.
Because the lobe has more samples than the support has unknowns, the problem is
over-determined and needs no regularisation without noise.

The unknown ``U`` lives on the pupil grid ``q = m + n``: integer multiples of the OTF pixel from
the main pupil centre, so the output map has exact coordinates even when ``B`` is not a whole
number of pixels.  The reference kernel must be sampled the way the frame's pupil was sampled
(``oversample``).

:class:`DeconvolutionSolver` is the solver of the ``"deconvolve"`` and
``"phase-shift-deconvolve"`` methods of :class:`~tiwfs.optics.retrieval.retriever.Retriever`: it
solves the lobe of either lobe source (:mod:`tiwfs.optics.retrieval.lobe_sources`), with the Wiener
weight measured on the spectrum rows that source names as noise.
"""

from __future__ import annotations

import copy
import math
from collections import deque

import numpy as np

from tiwfs.optics.pupil.apertures import Aperture, CircularPupil, transmission
from tiwfs.optics.retrieval.fft_plans import CirculantFilter, fast_length
from tiwfs.optics.retrieval.instrument_model import (
    EDGE_SAMPLES,
    SAMPLINGS,
    KernelModel,
    blur_kernel,
    inner_region,
    phase_differences,
    taper_blur,
    with_edge_ring,
)
from tiwfs.optics.retrieval.lobe_sources import LobeGrid
from tiwfs.optics.retrieval.options import RetrievalOptions


def _inner(a: np.ndarray, b: np.ndarray) -> float:
    """``Re <a, b>``: the real dot product of the interleaved (re, im) views."""
    return float(np.dot(a.view(np.float32).ravel(), b.view(np.float32).ravel()))


def _trim(values: np.ndarray, *axes_indices: np.ndarray):
    """Crop a 2-D array and its (row, column) index vectors to its non-zero bounding box."""
    rows = np.flatnonzero(values.any(axis=1))
    cols = np.flatnonzero(values.any(axis=0))
    box = (slice(rows[0], rows[-1] + 1), slice(cols[0], cols[-1] + 1))
    return values[box], axes_indices[0][box[0]], axes_indices[1][box[1]]


def _index_range(low: float, high: float) -> np.ndarray:
    """Integer pixel indices covering ``[low, high]`` with one pixel of margin each side."""
    return np.arange(math.floor(low) - 1, math.ceil(high) + 2)


class DeconvolutionSolver:
    """Support-constrained least-squares solution of eq. 15 for one lobe grid, reusable over
    many lobes (module docstring).

    Parameters
    ----------
    grid : LobeGrid
        The lobe's lags, built with :attr:`cut_margin` (grey edges reach past ``R + r``).
    options : RetrievalOptions
        ``support`` (default a disk of radius ``R``: the known main pupil support that
        constrains the solution), ``reference``, ``oversample``, ``regularization``,
        ``tolerance``, ``max_iterations``, ``reference_tilt``, ``kernel_margin`` and
        ``fft_backend``.

    Attributes
    ----------
    mask, inner : ndarray of bool
        Main pupil support (pixel centres) on the solution grid; its part beyond r of its edge.
    x, y : ndarray
        Pupil coordinates (m) of the solution grid: whole pupil pixels from the main pupil
        centre.
    last_iterations, last_regularization
        PCG iterations (all solves) and ``tau`` of the last :meth:`field`.
    last_solves, last_discrepancy
        PCG solves of the last :meth:`field` (1 unless ``regularization="discrepancy"``) and,
        for that rule, its data residual on the cut over the noise energy it aimed at
        (``nan`` otherwise).
    """

    #: Grey edge pixels reach past R and r, so the lobe reaches past R + r: keep 2 more pixels.
    cut_margin = 2.0
    #: Floor added to the kernel's power spectrum (1 at zero frequency) in the preconditioner,
    #: so that its zeros do not blow up the frequencies the support constraint must fix.
    preconditioner_floor = 3e-2
    #: Iterations over which the decay rate of the PCG steps is measured (two halves compared):
    #: fewer let the steps' jitter fake a fast decay, more delay the stop.
    error_window = 6
    #: PCG iterations each candidate model runs before ``oversample="auto"`` compares their
    #: data residuals (the mismatched model's residual stalls 10-30x above the other's).
    trial_iterations = 8
    #: ``oversample="auto"`` chooses on the first frame and keeps the model (frames of one
    #: instrument share it) until a frame's misfit exceeds this multiple of the chooser's.
    redecide_factor = 3.0
    #: The guard (:meth:`distrust`): waves of phase error per unit of relative data residual
    #: left by a model mismatch.  Measured 5 to 18 (reference 2 % too large and 0.2 pixel
    #: off; grey edges; finite detectors; the ray-traced Fizeau layout): the median.
    misfit_gain = 10.0
    #: Predicted errors (waves) below which plain's smaller error inside R - r cannot matter.
    inner_floor = 1e-3
    #: Morozov's safety factor: the discrepancy rule's data residual is this multiple of the
    #: noise energy.  1: the noise power is measured on the frame, not guessed, and without
    #: bias (0.97 to 1.04 of the Poisson law 1/N on average over 8 seeds at 1e7 to 1e9
    #: photons, 9-10 % scatter per frame: the lags' noise is correlated, docs/noise.md §1.3);
    #: a factor above 1, the classical margin for an underestimated noise level, would only
    #: add bias to a rule that already regularises more than the Wiener weight.
    discrepancy_factor = 1.0
    #: Relative tolerance on the residual energy at which the search stops: well below the
    #: 9-10 % scatter of the noise energy it aims at.
    discrepancy_tolerance = 0.02
    #: Most PCG solves of one search (each warm-started from the last).
    discrepancy_solves = 8
    #: The search's range of ``tau``: below 1e-10 single precision cannot tell ``tau`` from 0
    #: even on the kernel's weakest frequencies (|K|^2 ~ 1e-5); at 1 the weight matches the
    #: kernel's whole gain.
    tau_range = (1e-10, 1.0)
    #: Decades ``log tau`` moves down while every trial lies above the target (or up from a
    #: single trial at the floor).
    discrepancy_step = 2.0

    def __init__(self, grid: LobeGrid, options: RetrievalOptions) -> None:
        self.grid, self.regularization = grid, options.regularization
        self.tolerance, self.max_iterations = options.tolerance, options.max_iterations
        self.reference_tilt = options.reference_tilt
        geometry = grid.geometry
        support = options.support or CircularPupil(geometry.pupil_radius)
        reference = options.reference or CircularPupil(
            geometry.reference_radius, center=geometry.baseline_vector
        )
        samplings = SAMPLINGS if options.oversample == "auto" else (options.oversample,)
        margin = options.edge_margin if "exact" in samplings else 0.0
        # The output grid covers every candidate's unknowns (the edge ring included); each
        # model trims its own unknowns and kernel and pads its own grid.
        qy, qx = self._unknown_box(margin)
        # A taper of the frame blurs the lobe by the taper's spectrum: fold it into the kernel.
        self.taper_blur = taper_blur(grid)
        reach = 0 if self.taper_blur is None else (self.taper_blur[0].size - 1) // 2
        ky, kx = self._kernel_box(max(options.kernel_margin, reach))
        self.kernel_x, self.kernel_y = kx, ky
        self.trim_kernel = options.kernel_margin == 0
        pixel = grid.sampling.pupil_pixel
        self.x, self.y = qx * pixel, qy * pixel
        self.mask = support.inside(self.x[None, :], self.y[:, None])
        if not self.mask.any():
            raise ValueError("the main pupil support is empty on the deconvolution grid")
        self.inner = inner_region(self.mask, pixel, geometry.reference_radius)
        self.models = [
            self._model(sampling, support, reference, margin, options.fft_backend)
            for sampling in samplings
        ]
        self.model = self.models[0]
        # The known reference tilt's ramps, built once: per frame they are two multiplies.
        self.tilt_ramps = (
            None if self.reference_tilt == (0.0, 0.0) else self._tilt_ramps(self.reference_tilt)
        )
        self.last_iterations, self.last_regularization = 0, 0.0
        self.last_solves, self.last_discrepancy = 0, math.nan
        self.last_residual = self.last_plain_residual = self.last_fit_residual = math.nan
        self.last_noise_residual = self.last_difference = self.last_inner_difference = 0.0
        # The misfit of the frame on which oversample='auto' chose the model (None: not yet).
        self.decided: float | None = None if len(self.models) > 1 else math.inf

    @property
    def shape(self) -> tuple[int, int]:
        """The current model's padded grid."""
        return self.model.filters.shape

    @property
    def filters(self) -> CirculantFilter:
        """The current model's circulant filters (their ``backend`` names the transforms)."""
        return self.model.filters

    def _unknown_box(self, margin: float) -> tuple[np.ndarray, np.ndarray]:
        """Row and column pupil-pixel indices of the unknown field's box: the support's
        bounding disk of radius ``R`` plus ``margin`` pixels (and one for grey edges)."""
        reach = self.grid.geometry.pupil_radius / self.grid.sampling.pupil_pixel + margin
        q = _index_range(-reach, reach)
        return q, q

    def _kernel_box(self, margin: float) -> tuple[np.ndarray, np.ndarray]:
        """Row and column pupil-pixel indices ``n`` of the reference kernel's box around
        ``B``, ``margin`` pixels wider than the disk (calibration moves the kernel in it)."""
        geometry, pixel = self.grid.geometry, self.grid.sampling.pupil_pixel
        bx, by = geometry.baseline_vector
        reach = geometry.reference_radius + margin * pixel
        kx = _index_range((bx - reach) / pixel, (bx + reach) / pixel)
        ky = _index_range((by - reach) / pixel, (by + reach) / pixel)
        return ky, kx

    def _model(self, sampling, support, reference, margin, backend) -> KernelModel:
        """One candidate model of the instrument: the kernel of ``reference`` sampled by
        ``sampling`` and the unknown pixels of ``support`` (with the edge ring of free field
        for the continuous model)."""
        pixel = self.grid.sampling.pupil_pixel
        x, y = self.x[None, :], self.y[:, None]
        # Which pixels an edge touches needs no exact area: 8 x 8 sub-pixels serve any shape
        # (the edge ring covers what they miss).
        touched = (
            transmission(support, x, y, pixel, EDGE_SAMPLES if sampling == "exact" else sampling)
            > 0
        )
        if sampling == "exact":
            touched = with_edge_ring(touched, margin)
        touched, qy, qx = _trim(touched, np.arange(self.y.size), np.arange(self.x.size))
        kernel = self._sample_kernel(reference, sampling, self.kernel_y, self.kernel_x)
        ky, kx = self.kernel_y, self.kernel_x
        if self.trim_kernel:  # calibration moves the kernel in its box: keep it whole
            kernel, ky, kx = _trim(kernel, ky, kx)
        origin = (qy[0], qx[0])  # the model's box in the output grid
        qy, qx = qy + round(self.y[0] / pixel), qx + round(self.x[0] / pixel)
        # L[m] = sum_n U[m + n] k[n] is a convolution of U with the flipped kernel; on a padded
        # grid, lag m sits at index m + n_last - q_first (per axis), with no wrap-around.
        shape = tuple(fast_length(q.size + k.size - 1) for q, k in ((qy, ky), (qx, kx)))
        unknown = np.zeros(shape, dtype=np.complex64)
        unknown[: touched.shape[0], : touched.shape[1]] = touched
        # One thread: two FFTW threads were 10-20 % faster on a quiet 2-core machine, but up
        # to 9x slower while other processes loaded its cores (each transform waits for a
        # descheduled thread).
        filters = CirculantFilter(shape, unknown, threads=1, backend=backend)
        bx, by = self.grid.geometry.baseline_vector
        # Warm start: the plain estimate, the lobe read at q = m + round(B / pixel).
        shift = (round(by / pixel) - qy[0], round(bx / pixel) - qx[0])
        data_slices = self._placement((ky[-1] - qy[0], kx[-1] - qx[0]), shape)
        model = KernelModel(
            sampling,
            unknown,
            filters,
            origin,
            touched.shape,
            (ky, kx),
            data_slices,
            self._placement(shift, shape),
            self._place(self.grid.cut.astype(np.complex64), data_slices, shape),
        )
        model.set_kernel(kernel, shape)
        return model

    def _sample_kernel(
        self, aperture: Aperture, sampling: int | str, ky: np.ndarray, kx: np.ndarray
    ) -> np.ndarray:
        """The reference transmission on the kernel box's pupil-grid pixels ``(ky, kx)``,
        sampled by ``sampling`` and normalised to unit sum so that U keeps the scale of the
        lobe."""
        pixel = self.grid.sampling.pupil_pixel
        kernel = transmission(aperture, kx[None, :] * pixel, ky[:, None] * pixel, pixel, sampling)
        if kernel.sum() <= 0:
            raise ValueError("the reference aperture covers no pupil pixel")
        kernel = kernel / kernel.sum()
        return kernel if self.taper_blur is None else blur_kernel(kernel, self.taper_blur)

    def with_reference(self, reference: Aperture) -> DeconvolutionSolver:
        """A copy whose kernel samples another reference aperture in the same kernel box."""
        other = copy.copy(self)
        other.model = copy.copy(self.model)
        ky, kx = self.model.kernel_box
        kernel = self._sample_kernel(reference, self.model.sampling, ky, kx)
        other.model.set_kernel(kernel, self.model.filters.shape)
        other.models = [other.model]
        return other

    def predict(self, field: np.ndarray, model: KernelModel | None = None) -> np.ndarray:
        """The model lobe ``A U`` of a pupil field, on the padded grid."""
        model = model or self.model
        grid = np.zeros(model.filters.shape, dtype=np.complex64)
        grid[: field.shape[0], : field.shape[1]] = field
        # The same transforms as the solve's, without the support projection.
        return model.filters.apply(grid, model.prediction, project=False)

    def _placement(self, offset: tuple[int, int], shape: tuple[int, int]):
        """Slices placing the lobe (lag m) at grid index m + offset, clipped to the grid."""
        source, target = [], []
        for lags, shift, size in zip(
            (self.grid.lag_y, self.grid.lag_x), offset, shape, strict=True
        ):
            first, last = lags[0] + shift, lags[-1] + shift + 1
            low, high = max(first, 0), min(last, size)
            source.append(slice(low - first, high - first))
            target.append(slice(low, high))
        return tuple(source), tuple(target)

    def _plain(self, lobe: np.ndarray, model: KernelModel) -> np.ndarray:
        """The plain estimate on ``model``'s padded grid, the solve's warm start: the lobe
        read at ``q = m + round(B / pixel)``, on the model's unknowns."""
        field = self._place(lobe, model.start_slices, model.filters.shape)
        field *= model.unknown
        return field

    def _place(self, lobe: np.ndarray, slices, shape: tuple[int, int]) -> np.ndarray:
        grid = np.zeros(shape, dtype=np.complex64)
        source, target = slices
        grid[target] = lobe[source]
        return grid

    @staticmethod
    def wiener_weight(lobe_power: float, noise_power: float) -> float:
        """``tau = noise power / signal power`` of one lobe (per lag sample), the signal being
        the lobe's power less the noise's."""
        return noise_power / max(lobe_power - noise_power, noise_power)

    def field(self, lobe: np.ndarray, powers: tuple[float, float] | None) -> np.ndarray:
        """The pupil field of one lobe, the Wiener weight (``regularization="auto"``) or the
        discrepancy rule's ``tau`` (``"discrepancy"``, :meth:`discrepancy_search`) set by its
        ``powers``: the lobe's and the noise's mean power per lag sample
        (:func:`~tiwfs.optics.retrieval.lobe_sources.lobe_powers`, which the retriever's fringe
        check measures), ``None`` for a source without lags of noise alone (taken as noiseless).

        With several candidate models (``oversample="auto"``) the first frame lets them
        compete (:meth:`_solve_chosen`) and the winner, recorded in :attr:`model`, is kept for
        later frames unless one fits it :attr:`redecide_factor` times worse than the first did.
        :attr:`last_fit_residual`: the relative residual the guard and the model choice read
        for the misfit, the solution's own except under the discrepancy rule, which makes the
        final residual equal the noise by construction: there, the residual of the search's
        start (the Wiener weight's solution, on which :attr:`misfit_gain` was measured).
        :attr:`last_residual`, :attr:`last_plain_residual`: relative data residuals of the
        solution and of the plain estimate in that model; :attr:`last_iterations`: the kept
        model's iterations (the trials not included).
        """
        lobe_power, noise_power = powers or (1.0, 0.0)
        self.last_noise_residual = math.sqrt(noise_power / lobe_power)
        if self.regularization == "auto":
            tau = self.wiener_weight(lobe_power, noise_power)
        elif self.regularization == "discrepancy":
            # The search starts from the Wiener weight, the same frame's best guess.
            low, high = self.tau_range
            tau = min(max(self.wiener_weight(lobe_power, noise_power), low), high)
        else:
            tau = float(self.regularization)
        if self.tilt_ramps is not None:
            lobe = lobe * self.tilt_ramps[0]
        field, self.last_iterations, error = self._solve_chosen(lobe, tau, self.decided is None)
        if self._misfit() > self.redecide_factor * max(self.decided, 1e-6):
            # This frame fits the kept model worse than the frame that chose it: choose again.
            kept = (field, self.last_iterations, error)
            field, self.last_iterations, error = self._solve_chosen(lobe, tau, True, kept)
        self.last_solves, self.last_discrepancy = 1, math.nan
        if self.regularization == "discrepancy":
            field, tau = self.discrepancy_search(lobe, field, tau, noise_power, error)
        self.last_regularization = tau
        model = self.model
        plain = self._plain(lobe, model)
        self.last_plain_residual = self.relative_residual(lobe, plain, model)
        self.last_difference, self.last_inner_difference = self._differences(field, plain)
        # The model's box of unknowns into the output grid.
        (oy, ox), (ny, nx) = model.origin, model.size
        output = np.zeros(self.mask.shape, dtype=np.complex64)
        output[oy : oy + ny, ox : ox + nx] = field
        field = output
        return field if self.tilt_ramps is None else field * self.tilt_ramps[1]

    def _solve_chosen(
        self,
        lobe: np.ndarray,
        tau: float,
        choose: bool,
        kept: tuple[np.ndarray, int, np.ndarray] | None = None,
    ) -> tuple[np.ndarray, int, np.ndarray]:
        """Solve in the kept model, or first let the candidate models compete (``choose``):
        each runs :attr:`trial_iterations` and the best fit is kept, with its misfit.  The
        kept model then solves from the plain estimate, as on every later frame, so that a
        frame's map does not depend on the frames before it.  Returns the field, its
        iterations and its ``A U - L`` (:meth:`_lobe_error`); ``kept``, those of this frame
        in the current model, stand if the competition keeps that model (no second solve)."""
        current = self.model
        if choose and len(self.models) > 1:
            misfits = []
            for model in self.models:
                trial, _ = self.solve(lobe, tau, model, max_iterations=self.trial_iterations)
                misfits.append(self.relative_residual(lobe, trial, model))
            self.model = self.models[int(np.argmin(misfits))]
        if kept is not None and self.model is current:
            field, iterations, error = kept
        else:
            field, iterations = self.solve(lobe, tau, self.model)
            error = self._lobe_error(lobe, field, self.model)
        self.last_residual = self.last_fit_residual = self._relative(lobe, error, self.model)
        if choose:
            self.decided = self._misfit()
        return field, iterations, error

    def cut_residual_energy(self, lobe: np.ndarray, field: np.ndarray) -> tuple[float, int]:
        """``||P_W (A U - L)||^2`` of a field in the current model, and the number of data
        samples in the cut ``W`` (the lags the lobe source read)."""
        error = self._lobe_error(lobe, field, self.model)
        return self._cut_energy(error), int(np.count_nonzero(self.model.cut))

    def discrepancy_search(
        self,
        lobe: np.ndarray,
        field: np.ndarray,
        tau: float,
        noise_power: float,
        error: np.ndarray | None = None,
    ) -> tuple[np.ndarray, float]:
        """Morozov's discrepancy principle: the field and ``tau`` whose data residual on the
        cut equals :attr:`discrepancy_factor` times the noise energy ``noise_power * samples``.

        ``field`` is the solution at ``tau`` (the start), ``error`` its ``A U - L`` where
        the caller has it (:meth:`_lobe_error`; it saves a prediction).  The residual energy grows
        monotonically with ``tau`` from its least-squares floor ``E0``, and its excess about
        as a power of ``tau`` (``tau^2`` for Tikhonov at small ``tau``), so the search
        interpolates ``log(E - E0)`` linearly in ``log tau`` (:meth:`_next_log_tau`), ``E0``
        being the smallest energy seen.  Each trial is a PCG solve warm-started from the
        last, at most :attr:`discrepancy_solves` in all; it stops when the energy is within
        :attr:`discrepancy_tolerance` of the target.  A residual above the target at the
        lowest ``tau`` of :attr:`tau_range` (a noiseless frame, whose noise power is at the
        rounding floor, or a model misfit above the noise) keeps that lowest ``tau``; one
        below the target at the highest keeps the highest.  Sets :attr:`last_iterations` (all
        solves), :attr:`last_solves`, :attr:`last_discrepancy` (energy over target) and
        :attr:`last_residual` (the relative residual of the field returned).
        """
        model = self.model
        if error is None:
            error = self._lobe_error(lobe, field, model)
        energy, samples = self._cut_energy(error), int(np.count_nonzero(model.cut))
        rhs = None  # P_S A^H L, the same at every tau: made once, for the first solve
        target = self.discrepancy_factor * noise_power * samples
        low, high = (math.log(t) for t in self.tau_range)
        x, trials = math.log(tau), []  # (log tau, energy) of every solve
        while True:
            trials.append((x, energy))
            self.last_discrepancy = energy / target if target > 0 else math.inf
            if abs(energy - target) <= self.discrepancy_tolerance * target:
                break
            at_bound = x <= low if energy > target else x >= high
            if at_bound or self.last_solves >= self.discrepancy_solves:
                break
            x = min(max(self._next_log_tau(trials, target), low), high)
            if rhs is None:
                rhs = self.normal_rhs(lobe, model)
            field, iterations = self.solve(lobe, math.exp(x), model, start=field, rhs=rhs)
            self.last_iterations += iterations
            self.last_solves += 1
            error = self._lobe_error(lobe, field, model)
            energy = self._cut_energy(error)
        self.last_residual = self._relative(lobe, error, model)
        return field, math.exp(x)

    def _next_log_tau(self, trials: list[tuple[float, float]], target: float) -> float:
        """The next trial ``log tau`` of :meth:`discrepancy_search` from its ``trials``.

        No trial below the target yet: :attr:`discrepancy_step` decades down.  Otherwise the
        excess ``E - E0`` over the smallest energy ``E0`` is interpolated as a power of ``tau``
        through the two trials nearest the target (power 2, Tikhonov's, with only one), kept
        strictly inside the bracket of the root where there is one (bisection otherwise).
        """
        decade = math.log(10.0)
        x_low, e_low = min(trials, key=lambda trial: trial[1])
        if e_low > target:
            return x_low - self.discrepancy_step * decade
        # (distance from the target, log tau, log excess); a trial within the tolerance has
        # already ended the search, so the target lies above e_low.
        excess = sorted(
            (abs(math.log(e / target)), x, math.log(e - e_low)) for x, e in trials if e > e_low
        )
        if not excess:
            return x_low + self.discrepancy_step * decade
        goal = math.log(target - e_low)
        _, x1, h1 = excess[0]
        slope = 2.0
        if len(excess) > 1 and excess[1][1] != x1:
            _, x2, h2 = excess[1]
            # A flat or falling pair is the solves' own rounding: keep Tikhonov's power.
            slope = max((h2 - h1) / (x2 - x1), 0.5)
        guess = x1 + (goal - h1) / slope
        below = [x for x, e in trials if e < target]
        above = [x for x, e in trials if e > target]
        if below and above:
            left, right = max(below), min(above)
            margin = 0.05 * (right - left)
            if not left + margin <= guess <= right - margin:
                guess = 0.5 * (left + right)
        return guess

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

    def relative_residual(self, lobe: np.ndarray, field: np.ndarray, model: KernelModel) -> float:
        """``||A U - L|| / ||L||`` of a pupil field ``U`` in one model, on the padded grid
        (the whole grid is data: the lobe is zero outside its cut)."""
        return self._relative(lobe, self._lobe_error(lobe, field, model), model)

    def _lobe_error(self, lobe: np.ndarray, field: np.ndarray, model: KernelModel) -> np.ndarray:
        """``A U - L`` of a pupil field ``U`` in one model, on the padded grid: one prediction
        serves both measures of the fit (:meth:`_relative`, :meth:`_cut_energy`)."""
        return self.predict(field, model) - self._place(
            lobe, model.data_slices, model.filters.shape
        )

    def _relative(self, lobe: np.ndarray, error: np.ndarray, model: KernelModel) -> float:
        """``||A U - L|| / ||L||`` from the ``error`` ``A U - L`` of :meth:`_lobe_error`."""
        data = self._place(lobe, model.data_slices, model.filters.shape)
        return float(np.sqrt(_inner(error, error) / _inner(data, data)))

    def _cut_energy(self, error: np.ndarray) -> float:
        """``||P_W (A U - L)||^2`` from the current model's ``error`` ``A U - L``."""
        cut = error * self.model.cut
        return _inner(cut, cut)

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
        rz = _inner(residual, preconditioned)
        half = self.error_window // 2
        steps = deque(maxlen=2 * half)  # squared step norms ||step * direction||^2
        scratch = np.empty_like(field)  # the scaled updates, without a temporary per update
        iterations = 0
        # rz = 0 only for an exact solution (e.g. an empty lobe): nothing left to do.
        while iterations < cap and rz > 0:
            iterations += 1
            image = apply(direction, gain)
            step = rz / _inner(direction, image)
            field += np.multiply(direction, step, out=scratch)
            residual -= np.multiply(image, step, out=scratch)
            steps.append(step * step * _inner(direction, direction))
            if len(steps) == steps.maxlen and self._converged(steps, half, field):
                break
            preconditioned = apply(residual, inverse_gain)
            rz_next = _inner(residual, preconditioned)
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
        return error <= self.tolerance * math.sqrt(_inner(field, field))

    def _tilt_ramps(self, tilt: tuple[float, float]) -> tuple[np.ndarray, np.ndarray]:
        """Phase ramps of a reference-arm OPD slope ``tilt`` on the lobe and the pupil grids."""
        k = 2 * np.pi / self.grid.sampling.wavelength
        sx, sy = tilt
        lobe_x, lobe_y = self.grid.x, self.grid.y
        lobe_ramp = np.exp(-1j * k * (sx * lobe_x[None, :] + sy * lobe_y[:, None]))
        pupil_ramp = np.exp(1j * k * (sx * self.x[None, :] + sy * self.y[:, None]))
        return lobe_ramp.astype(np.complex64), pupil_ramp.astype(np.complex64)

    def data_residual(
        self, lobe: np.ndarray, tilt: tuple[float, float], tau: float = 0.0
    ) -> np.ndarray:
        """``(A U - L) / ||L||`` on the padded grid, ``U`` solved for a trial reference tilt.

        Only the true reference lets the support-constrained model fit the lobe, which is what
        :func:`~tiwfs.optics.retrieval.calibration.estimate_reference_tilt` and
        :func:`~tiwfs.optics.retrieval.calibration.calibrate_reference` minimise.
        """
        lobe_ramp, _ = self._tilt_ramps(tilt)
        demodulated = lobe * lobe_ramp
        field, _ = self.solve(demodulated, tau)
        data = self._place(demodulated, self.model.data_slices, self.model.filters.shape)
        return (self.predict(field) - data) / np.linalg.norm(data)

    def data_misfit(self, lobe: np.ndarray, tilt: tuple[float, float], tau: float = 0.0) -> float:
        """Relative residual ``||A U - L|| / ||L||`` (the norm of :meth:`data_residual`)."""
        return float(np.linalg.norm(self.data_residual(lobe, tilt, tau)))
