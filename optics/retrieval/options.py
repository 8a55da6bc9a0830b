"""The settings of a crossed-OTF retrieval, for every lobe source and solver, in one object.

A :class:`RetrievalOptions` is checked once, when it is made: every retriever
(:class:`tiwfs.optics.retrieval.retriever.Retriever`, whatever its method) takes the same object,
and each part of it reads the fields it uses (the deconvolution's solver its own, the
phase-stepped lobe source its own).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from tiwfs.optics.pupil.apertures import Aperture
from tiwfs.optics.retrieval.fft_plans import BACKENDS
from tiwfs.optics.retrieval.phase_shift import MAX_CONDITION
from tiwfs.optics.retrieval.unwrap_methods import UNWRAP_METHODS

#: The deconvolution's rules for choosing ``tau`` from the frame (docs/methods.md §2.3).
REGULARIZATION_RULES = ("auto", "wiener", "discrepancy")


@dataclass(frozen=True)
class RetrievalOptions:
    """What a retrieval may be told besides the frames and the known geometry.

    Parameters
    ----------
    support : Aperture, optional
        Main pupil support (circle, obscuration, spiders, segments) centred on the origin;
        default a disk of radius ``R``.  It masks the output map and, for the deconvolution,
        constrains the solution.
    unwrap : str
        ``"auto"`` (quality-guided unwrapping when the wrapped map has jumps), ``"quality"``,
        ``"least-squares"`` or ``"none"``.
    apodization : float or "auto"
        Tukey taper of the frame, the fraction of each axis that is tapered (0: none, 1: a Hann
        window).  A detector that truncates the PSF wings spreads the large central OTF term
        into the lobe by the truncation's sinc; a taper trades that leakage for a slight blur
        of the lobe.  ``"auto"`` (default): none, except that a single-frame deconvolution
        whose first frame shows that leakage above its noise (lags of the lobe's box outside
        its cut, :func:`~tiwfs.optics.retrieval.instrument_model.truncation_leakage`) tapers
        by :data:`~tiwfs.optics.retrieval.instrument_model.AUTO_TAPER` from then on.
    workers : int
        Threads for ``scipy.fft`` (-1: all cores).
    allow_overlap : bool
        Accept a baseline ``B <= 3R + r`` for a single frame, with a warning.  A phase-stepped
        set needs only ``B > R + r`` and never overlaps the central term.
    reference : Aperture, optional
        Deconvolution: reference aperture in pupil coordinates (centred on the baseline
        vector); default a disk of radius ``r`` at ``B``.
    oversample : "auto", int, "exact" or "band"
        Deconvolution: how the solver's model samples the reference (and finds the pixels the
        main support touches).  ``"exact"``: the continuous reference disk integrated over
        each pupil pixel (exact area fractions), with the main field free on a ring of
        ``edge_margin`` pixels around the support, the model of a continuous pupil drawn
        with grey edges and transformed periodically (docs/methods.md §2.5).  ``"band"``: the
        reference disk's continuous spectrum kept inside the band a detector of finite extent
        sees (:mod:`~tiwfs.optics.retrieval.instrument_model`), with the same edge ring, the model
        of an instrument and of other simulators' matrix transforms.  ``1``: pixel-centre
        sampling, the hard edges a simulator draws on its grid
        (:func:`~tiwfs.optics.propagation.two_arm.two_arm_pupil`'s default); ``k > 1``: a
        ``k x k`` sub-pixel grid (a simulator's grey edges).  ``"auto"`` (the default) tries
        ``1``, ``"exact"`` and ``"band"`` on each retriever's first frame and keeps the one
        whose prediction fits the lobe better; the kernel must match the frame: a one-pixel
        difference along its edge costs more than the plain method's error.
    edge_margin : float
        Deconvolution, ``"exact"`` and ``"band"`` models only: pixels around the support
        where the main field stays free (a finite detector band-limits the pupil, whose
        field then rings past its edge).
    regularization : float, "auto", "wiener" or "discrepancy"
        Deconvolution: Tikhonov weight ``tau``; the unit-sum kernel has gain 1 at zero
        frequency.  ``"wiener"`` sets it per frame to the Wiener ratio ``tau = noise power /
        signal power`` of the lobe, the noise power measured on OTF lags that hold no signal
        (the lobe's columns away from its rows); a noiseless frame gets ``tau ~ 0``.
        ``"auto"`` (default): on a noisy frame, the Wiener solution or the discrepancy
        rule's, whichever the guard estimates the smaller error for
        (:meth:`~tiwfs.optics.retrieval.regularization.RegularizationRules.better_rule`),
        else the Wiener weight.
        ``"discrepancy"`` (Morozov) solves for the ``tau`` whose data residual on the cut
        equals the noise energy that same noise power predicts (a few PCG solves;
        :meth:`~tiwfs.optics.retrieval.deconvolution.DeconvolutionSolver.discrepancy_search`,
        docs/methods.md §2.3).
    tolerance : float
        Deconvolution: iterations stop when the estimated relative error of the field,
        ``||U_k - U|| / ||U_k||``, falls below ``tolerance``, or after ``max_iterations``.
        The estimate extrapolates the geometric decay of the PCG steps
        (:meth:`~tiwfs.optics.retrieval.deconvolution.DeconvolutionSolver.solve`).  With a uniform
        amplitude a relative field error ``e`` is a phase error of about ``e / (2 pi sqrt 2)``
        waves RMS: the default ``2.5e-3`` aims at about lambda/3500; the estimate is optimistic
        on slowly converging frames (lambda/1800 measured on the paper's turbulence case,
        docs/methods.md §2.4).  A tighter tolerance with a higher cap does not help a frame
        the model misfits (another simulator's, ~1e-4 of the lobe): past ~100 iterations the
        single-precision solve drifts along the modes only the support fixes (val22's
        noiseless HCIPy/POPPY frames: 0.0006-0.0007 waves inside R - r at the defaults,
        0.007-0.018 at ``tolerance=1e-5, max_iterations=1000``; docs/methods.md §2.5).
    max_iterations : int
        Deconvolution: hard cap on the iterations.
    reference_tilt : tuple of float
        Deconvolution: known OPD slopes ``(dOPD/dx, dOPD/dy)`` (m/m) of the reference arm, e.g.
        from :func:`~tiwfs.optics.retrieval.reference.calibration.estimate_reference_tilt` on a
        calibration frame; the model of eq. 15 assumes a flat reference, and even a twentieth
        of a wave of tilt across it costs accuracy.
    kernel_margin : float
        Deconvolution: pixels of margin kept around the reference kernel instead of trimming
        it to its bounding box (for
        :func:`~tiwfs.optics.retrieval.reference.calibration.calibrate_reference`, which moves
        and resizes the kernel).
    self_calibration : bool
        Deconvolution: on a retriever's first frame, fit the reference kernel of a continuous
        model (``"exact"`` or ``"band"``) to the frame, its centre, radius and (band) edge
        profile (:func:`~tiwfs.optics.retrieval.reference.kernel_fit.fit_kernel`), and keep the fit
        (``solver.calibration``) for later frames; a disk reference only.
    interior : bool
        Deconvolution: where the frame shows a smooth phase inside ``R - r``, take the map's
        interior from the inversion of the reference disk's average by a smooth phase
        (:mod:`~tiwfs.optics.retrieval.interior`; recorded in ``Retrieval.acceptance``);
        ``False`` keeps the deconvolved interior everywhere.  A disk reference only.
    fft_backend : {"auto", "fftw", "fftw-measure", "scipy"}
        Deconvolution: transforms of the solver's filters
        (:class:`~tiwfs.optics.retrieval.fft_plans.CirculantFilter`): ``"auto"`` uses estimated FFTW
        plans where pyFFTW is installed (1.05-1.6x faster than ``scipy.fft`` per frame in
        benchmarks/bench_deconvolution.py, and repeatable bit for bit); ``"fftw-measure"`` is
        faster on some grids, with rounding that may differ between processes.
    normalise_flux : bool
        Phase shifting: divide each frame by its own total flux before combining, so that
        frame-to-frame intensity changes (scintillation, source variation) cancel; otherwise
        all frames are divided by their mean flux.
    max_condition : float
        Phase shifting: largest accepted condition number of the steps' design matrix (see
        :func:`~tiwfs.optics.retrieval.phase_shift.phase_shift_weights`); it bounds the noise
        amplification.

    Raises
    ------
    ValueError
        Naming the first field whose value lies outside its range, with the range.
    """

    support: Aperture | None = None
    unwrap: str = "auto"
    apodization: float | str = "auto"
    workers: int = -1
    allow_overlap: bool = False
    reference: Aperture | None = None
    oversample: int | str = "auto"
    edge_margin: float = 2.0
    regularization: float | str = "auto"
    tolerance: float = 2.5e-3
    max_iterations: int = 80
    reference_tilt: tuple[float, float] = (0.0, 0.0)
    kernel_margin: float = 0.0
    self_calibration: bool = True
    interior: bool = True
    fft_backend: str = "auto"
    normalise_flux: bool = True
    max_condition: float = MAX_CONDITION

    def __post_init__(self) -> None:
        if self.unwrap not in UNWRAP_METHODS:
            raise ValueError(f"unwrap must be one of {UNWRAP_METHODS}, got {self.unwrap!r}")
        if self.apodization != "auto" and not (
            isinstance(self.apodization, int | float) and 0 <= self.apodization <= 1
        ):
            raise ValueError(
                f"apodization must be 'auto' or lie in [0, 1], got {self.apodization!r}"
            )
        if self.regularization not in REGULARIZATION_RULES and not (
            isinstance(self.regularization, int | float) and 0 <= self.regularization < math.inf
        ):
            raise ValueError(
                "regularization must be 'auto', 'wiener', 'discrepancy' or a finite number >= 0, "
                "got "
                f"{self.regularization!r}"
            )
        if not 0 < self.tolerance < 1:
            raise ValueError(f"tolerance must lie in (0, 1), got {self.tolerance!r}")
        if self.max_iterations < 1:
            raise ValueError(f"max_iterations must be >= 1, got {self.max_iterations!r}")
        tilt = tuple(float(v) for v in self.reference_tilt)
        if len(tilt) != 2 or not all(math.isfinite(v) for v in tilt):
            raise ValueError(
                f"reference_tilt must be two finite slopes, got {self.reference_tilt!r}"
            )
        object.__setattr__(self, "reference_tilt", tilt)
        if self.oversample not in ("auto", "exact", "band") and not (
            isinstance(self.oversample, int) and self.oversample >= 1
        ):
            raise ValueError(
                "oversample must be 'auto', 'exact', 'band' or an integer >= 1, got "
                f"{self.oversample!r}"
            )
        if not 0 <= self.edge_margin <= 10:
            raise ValueError(f"edge_margin must lie in [0, 10] pixels, got {self.edge_margin!r}")
        if not 0 <= self.kernel_margin < math.inf:
            raise ValueError(
                f"kernel_margin must be a finite number >= 0, got {self.kernel_margin!r}"
            )
        if self.fft_backend not in BACKENDS:
            raise ValueError(f"fft_backend must be one of {BACKENDS}, got {self.fft_backend!r}")
        if not (math.isfinite(self.max_condition) and self.max_condition >= 1):
            raise ValueError(
                f"max_condition must be a finite number >= 1, got {self.max_condition!r}"
            )
