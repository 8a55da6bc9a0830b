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
leave hardly any residual while they still carry most of the error.  The lobe has more
samples than the support has unknowns: without noise no regularisation is needed.

The unknown ``U`` lives on the pupil grid ``q = m + n``: integer multiples of the OTF pixel from
the main pupil centre, so the output map has exact coordinates even when ``B`` is not a whole
number of pixels.  The reference kernel must be sampled the way the frame's pupil was sampled
(``oversample``).

:class:`DeconvolutionSolver` is the solver of the ``"deconvolve"`` and
``"phase-shift-deconvolve"`` methods of :class:`~tiwfs.optics.retrieval.retriever.Retriever`: it
solves the lobe of either lobe source (:mod:`tiwfs.optics.retrieval.lobe_sources`), with the Wiener
weight measured on the spectrum rows that source names as noise.  Its parts, one concern per
module: this one sets up the models of the instrument and runs one lobe through them
(:meth:`DeconvolutionSolver.field`); :mod:`tiwfs.optics.retrieval.conjugate_gradients` solves
the normal equations; :mod:`tiwfs.optics.retrieval.regularization` chooses ``tau``;
:mod:`tiwfs.optics.retrieval.acceptance` judges whether the solution may replace the plain
estimate; :mod:`tiwfs.optics.retrieval.interior` inverts the disk's average inside ``R - r``
where the phase is smooth.
"""

from __future__ import annotations

import copy
import math

import numpy as np

from tiwfs.optics.pupil.apertures import Aperture, CircularPupil, transmission
from tiwfs.optics.retrieval.acceptance import AcceptanceGuard
from tiwfs.optics.retrieval.conjugate_gradients import ConjugateGradients, inner_product
from tiwfs.optics.retrieval.fft_plans import CirculantFilter, fast_length
from tiwfs.optics.retrieval.instrument_model import (
    BAND_REACH,
    CONTINUOUS,
    EDGE_SAMPLES,
    SAMPLINGS,
    KernelModel,
    band_limited_kernel,
    blur_kernel,
    field_taper,
    inner_region,
    taper_blur,
    through_taper,
    with_edge_ring,
)
from tiwfs.optics.retrieval.interior import refine_interior
from tiwfs.optics.retrieval.lobe_sources import LobeGrid
from tiwfs.optics.retrieval.options import RetrievalOptions
from tiwfs.optics.retrieval.reference.kernel_fit import converged_choice, fit_or_keep
from tiwfs.optics.retrieval.reference.kernel_report import KernelFit
from tiwfs.optics.retrieval.regularization import RegularizationRules


def _trim(values: np.ndarray, *axes_indices: np.ndarray):
    """Crop a 2-D array and its (row, column) index vectors to its non-zero bounding box."""
    rows = np.flatnonzero(values.any(axis=1))
    cols = np.flatnonzero(values.any(axis=0))
    box = (slice(rows[0], rows[-1] + 1), slice(cols[0], cols[-1] + 1))
    return values[box], axes_indices[0][box[0]], axes_indices[1][box[1]]


def _is_disk(aperture: Aperture) -> bool:
    """Whether an aperture is a disk (obscured or not) whose centre and radius can be fitted."""
    return isinstance(aperture, CircularPupil) and not aperture.spider_vanes


def _index_range(low: float, high: float) -> np.ndarray:
    """Integer pixel indices covering ``[low, high]`` with one pixel of margin each side."""
    return np.arange(math.floor(low) - 1, math.ceil(high) + 2)


class DeconvolutionSolver(ConjugateGradients, RegularizationRules, AcceptanceGuard):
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
    #: PCG iterations each candidate model runs before ``oversample="auto"`` compares their
    #: data residuals (the mismatched model's residual stalls 10-30x above the other's).
    trial_iterations = 8
    #: ``oversample="auto"`` chooses on the first frame and keeps the model (frames of one
    #: instrument share it) until a frame's misfit exceeds this multiple of the chooser's.
    redecide_factor = 3.0
    #: Waves of predicted error (``misfit_gain`` times the fitted kernel's misfit, the
    #: noise's removed) above which the self-calibration's fit is not kept: a good fit
    #: predicts 0.0005-0.002 (HCIPy's and our own frames), a defocused reference arm 0.076.
    fit_trust = 0.01
    #: Where the pixel-centre model's trial misfit is this many times below the continuous
    #: models' best, the frame was drawn on the pupil grid and no kernel is fitted (measured:
    #: 2.1 to 12 on Table 1's frames, 1.26 on a grey-edged frame whose REFDIAM is 10 % off).
    pixel_fit_ratio = 1.8
    finite_detector = False  #: The detector cuts the PSF (``kernel_fit.for_finite_detector``).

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
        margin = options.edge_margin if set(samplings) & set(CONTINUOUS) else 0.0
        # The output grid covers every candidate's unknowns (the edge ring included); each
        # model trims its own unknowns and kernel and pads its own grid.
        qy, qx = self._unknown_box(margin)
        # A frame's taper blurs the lobe (folded into the kernel); the band model's map is read
        # through its square root (instrument_model).
        self.taper_blur = taper_blur(grid)
        self.field_taper = field_taper(grid)
        reach = 0 if self.taper_blur is None else (self.taper_blur[0].size - 1) // 2
        if "band" in samplings:  # the band-limited kernel's sinc tails
            reach += BAND_REACH
        calibrates = options.self_calibration and bool(set(samplings) & set(CONTINUOUS))
        self.fit_reference = reference if calibrates and _is_disk(reference) else None  # fit it
        disk = _is_disk(reference) and reference.obscuration_radius == 0
        self.disk_reference = reference if options.interior and disk else None
        self.calibration: KernelFit | None = None
        self.fit_pending = self.fit_reference is not None  # fit on the next deciding frame
        # A fit not kept (not explaining the frame): the retriever refuses a header beyond it.
        self.untrusted_calibration: KernelFit | None = None
        # The frame's noise on the lobe's grid, set by the retriever before each lobe.
        self.noise_sample: np.ndarray | None = None
        # The header's baseline and reference radius where rebuilt at fitted ones, else None.
        self.header_reference: tuple[tuple[float, float], float] | None = None
        ky, kx = self._kernel_box(max(options.kernel_margin, reach))
        self.kernel_x, self.kernel_y, self.kernel_reach = kx, ky, reach
        self.kernel_margin, self.trim_kernel = options.kernel_margin, options.kernel_margin == 0
        self.samplings, self.support, self.edge_ring = samplings, support, margin
        self.fft_backend = options.fft_backend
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
        self.last_noise_residual = 0.0
        self.last_solution: tuple[np.ndarray, np.ndarray] | None = None
        self.last_interior = self.interior_inversion = None  # refine_interior's record, cache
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

    def _kernel_box(
        self, margin: float, reference: CircularPupil | None = None
    ) -> tuple[np.ndarray, np.ndarray]:
        """Row and column pupil-pixel indices ``n`` of the reference kernel's box around
        ``B`` (or ``reference``'s centre), ``margin`` pixels wider than the disk (of radius
        ``r``, or ``reference``'s)."""
        geometry, pixel = self.grid.geometry, self.grid.sampling.pupil_pixel
        bx, by = geometry.baseline_vector if reference is None else reference.center
        radius = geometry.reference_radius if reference is None else reference.radius
        reach = radius + margin * pixel
        kx = _index_range((bx - reach) / pixel, (bx + reach) / pixel)
        ky = _index_range((by - reach) / pixel, (by + reach) / pixel)
        return ky, kx

    def _model(
        self, sampling, support, reference, margin, backend, box=None, edge_variance=0.0
    ) -> KernelModel:
        """One candidate model of the instrument: the kernel of ``reference`` sampled by
        ``sampling`` (the band one's edge softened by ``edge_variance``) on the kernel box
        ``box`` = ``(ky, kx, trim)`` (default the solver's, trimmed unless a
        ``kernel_margin`` was asked for) and the unknown pixels of ``support`` (with the edge
        ring of free field for the continuous models)."""
        pixel = self.grid.sampling.pupil_pixel
        x, y = self.x[None, :], self.y[:, None]
        # Which pixels an edge touches needs no exact area: 8 x 8 sub-pixels serve any shape
        # (the edge ring covers what they miss).
        continuous = sampling in CONTINUOUS
        touched = transmission(support, x, y, pixel, EDGE_SAMPLES if continuous else sampling) > 0
        if continuous:
            touched = with_edge_ring(touched, margin)
        touched, qy, qx = _trim(touched, np.arange(self.y.size), np.arange(self.x.size))
        ky, kx, trim = box or (self.kernel_y, self.kernel_x, self.trim_kernel)
        kernel = self._sample_kernel(reference, sampling, ky, kx, edge_variance)
        if trim:  # calibrate_reference moves the kernel in its box: keep it whole
            kernel, ky, kx = _trim(kernel, ky, kx)
        origin = (qy[0], qx[0])  # the model's box in the output grid
        qy, qx = qy + round(self.y[0] / pixel), qx + round(self.x[0] / pixel)
        # L[m] = sum_n U[m + n] k[n] is a convolution of U with the flipped kernel; on a padded
        # grid, lag m sits at index m + n_last - q_first (per axis), with no wrap-around.
        shape = tuple(fast_length(q.size + k.size - 1) for q, k in ((qy, ky), (qx, kx)))
        unknown = np.zeros(shape, dtype=np.complex64)
        unknown[: touched.shape[0], : touched.shape[1]] = touched
        # One thread: two FFTW threads were 10-20 % faster on a quiet 2-core machine, up to 9x
        # slower while other processes loaded its cores (a transform waits for its threads).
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
        self,
        aperture: Aperture,
        sampling: int | str,
        ky: np.ndarray,
        kx: np.ndarray,
        edge_variance: float = 0.0,
    ) -> np.ndarray:
        """The reference transmission on the kernel box's pupil-grid pixels ``(ky, kx)``,
        sampled by ``sampling`` (``"band"``: :func:`band_limited_kernel`, its edge softened
        by a Gaussian of ``edge_variance`` pixels squared) and normalised to unit sum so that
        U keeps the scale of the lobe."""
        pixel = self.grid.sampling.pupil_pixel
        if sampling == "band":
            kernel = band_limited_kernel(aperture, ky, kx, pixel, edge_variance)
        else:
            x, y = kx[None, :] * pixel, ky[:, None] * pixel
            kernel = transmission(aperture, x, y, pixel, sampling)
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

    def field(self, lobe: np.ndarray, powers: tuple[float, float] | None) -> np.ndarray:
        """The pupil field of one lobe, the Wiener weight (``regularization="wiener"``), the
        discrepancy rule's ``tau`` (``"discrepancy"``, :meth:`discrepancy_search`) or the
        better of the two by the guard's estimate (``"auto"``, :meth:`better_rule`) set by its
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
        self.cached_verdict = None  # better_rule's verdict is for this lobe's solution only
        self.last_noise_residual = math.sqrt(noise_power / lobe_power)
        if self.regularization in ("auto", "wiener"):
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
        elif self.regularization == "auto":
            field, tau = self.better_rule(lobe, field, tau, noise_power, error)
        self.last_regularization = tau
        model = self.model
        plain = self._plain(lobe, model)
        self.last_plain_residual = self.relative_residual(lobe, plain, model)
        self.last_solution = (lobe, field)  # what the guard judges (AcceptanceGuard.judge)
        # The model's box of unknowns into the output grid.
        (oy, ox), (ny, nx) = model.origin, model.size
        output = np.zeros(self.mask.shape, dtype=np.complex64)
        output[oy : oy + ny, ox : ox + nx] = field
        # Only the band model's unknown, the detector's sharp-band field, rings at its edge.
        banded = self.field_taper is not None and model.sampling == "band"
        field = through_taper(output, self.field_taper) if banded else output
        field = refine_interior(self, field, plain, noise_power)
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
        pixel_choice = None  # a pixel-centre model the trials chose, before any fit
        if choose and len(self.models) > 1:
            misfits = []
            for model in self.models:
                trial, _ = self.solve(lobe, tau, model, max_iterations=self.trial_iterations)
                misfits.append(self.relative_residual(lobe, trial, model))
            self.model = self.models[int(np.argmin(misfits))]
            if self.model.sampling not in CONTINUOUS:
                pixel_choice = self.model
            continuous = [i for i, m in enumerate(self.models) if m.sampling in CONTINUOUS]
            closest = min(continuous, key=lambda i: misfits[i]) if continuous else None
            # A frame drawn on the pupil grid fits the pixel-centre trial clearly better (2.1
            # to 12 times on Table 1's frames): no fit.
            clear = (
                not self.finite_detector
                and pixel_choice is not None
                and closest is not None
                and self.pixel_fit_ratio * min(misfits) < misfits[closest]
            )
            if self.fit_reference is not None and not clear:
                # A header that is off misfits every kernel (a continuous pupil's frame with
                # REFDIAM 10 % off fits the pixel-centre trial 1.26 times better): the
                # continuous models are fitted, and choose between themselves, before they
                # are judged against the pixel-centre one.
                self.model = self.models[closest]
                self.fit_pending = True
            elif self.model.sampling in CONTINUOUS:
                self.model = converged_choice(self, lobe, tau)
        if self.fit_pending and self.model.sampling in CONTINUOUS:
            self.calibration = fit_or_keep(self, lobe, tau, pixel_choice)
            kept = None  # the kernel changed: solve again, from the plain estimate
        if kept is not None and self.model is current:
            field, iterations, error = kept
        else:
            field, iterations = self.solve(lobe, tau, self.model)
            error = self._lobe_error(lobe, field, self.model)
        self.last_residual = self.last_fit_residual = self._relative(lobe, error, self.model)
        if choose:
            self.decided = self._misfit()
        return field, iterations, error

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
        return float(np.sqrt(inner_product(error, error) / inner_product(data, data)))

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
        :func:`~tiwfs.optics.retrieval.reference.calibration.estimate_reference_tilt` and
        :func:`~tiwfs.optics.retrieval.reference.calibration.calibrate_reference` minimise.
        """
        lobe_ramp, _ = self._tilt_ramps(tilt)
        demodulated = lobe * lobe_ramp
        field, _ = self.solve(demodulated, tau)
        data = self._place(demodulated, self.model.data_slices, self.model.filters.shape)
        return (self.predict(field) - data) / np.linalg.norm(data)

    def data_misfit(self, lobe: np.ndarray, tilt: tuple[float, float], tau: float = 0.0) -> float:
        """Relative residual ``||A U - L|| / ||L||`` (the norm of :meth:`data_residual`)."""
        return float(np.linalg.norm(self.data_residual(lobe, tilt, tau)))
