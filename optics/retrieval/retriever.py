"""Crossed-OTF wavefront retrieval (Henault 2005, eqs. 11-17): a lobe source and a solver.

The OTF of the fringed PSF (its inverse Fourier transform) holds, centred at ``-B``, the main
pupil field convolved with the reference disk (eq. 15).  A :class:`Retriever` composes

- a lobe source (:mod:`tiwfs.optics.retrieval.lobe_sources`), which reads that lobe on its ``R + r``
  cut from one frame (:class:`~tiwfs.optics.retrieval.lobe_sources.FrameLobe`, ``B > 3R + r``) or
  from a set of frames with known reference-arm phase steps
  (:class:`~tiwfs.optics.retrieval.lobe_sources.PhaseSteppedLobe`, ``B > R + r``), and
- a solver, which turns the lobe into the complex pupil map whose phase is the WFE: the lobe
  itself (:class:`PlainSolver`, eq. 17) or the field that solves eq. 15 on the known support
  (:class:`~tiwfs.optics.retrieval.deconvolution.DeconvolutionSolver`),

both configured by one :class:`~tiwfs.optics.retrieval.options.RetrievalOptions`.  The four
combinations are the :data:`METHODS`, named as FITS headers and JSON reports record them.  A
retriever is built once per geometry (lag window, gather indices, optical-axis phase ramp,
solver grids), so that each frame costs its transforms, a gather and an ``angle``.

Only what an instrument knows enters here: the frames, their sampling, the pupil and reference
geometry, the phase steps and the main pupil support.  The true wavefront never does.
"""

from __future__ import annotations

import warnings
from collections.abc import Sequence
from dataclasses import dataclass, replace

import numpy as np

from tiwfs.optics.io.frame import Frame
from tiwfs.optics.pupil.apertures import CircularPupil
from tiwfs.optics.pupil.sampling import Geometry, Sampling
from tiwfs.optics.retrieval.acceptance import Acceptance
from tiwfs.optics.retrieval.deconvolution import DeconvolutionSolver
from tiwfs.optics.retrieval.instrument_model import AUTO_TAPER, FringeCheck, truncation_leakage
from tiwfs.optics.retrieval.lobe_sources import (
    FrameLobe,
    LobeGrid,
    PhaseSteppedLobe,
    check_frame_set,
)
from tiwfs.optics.retrieval.options import RetrievalOptions
from tiwfs.optics.retrieval.reference.kernel_fit import for_finite_detector, untrusted_fit_note
from tiwfs.optics.retrieval.reference.kernel_report import FOLLOW_SHIFT_PIXELS, KernelFit
from tiwfs.optics.retrieval.unwrap import unwrap as unwrap_phase

#: Fewest map pixels across the pupil diameter 2R a retrieval accepts: below three, the map has
#: no interior pixel and no pixel pitch (a single column), so not even a tilt is measured.
MIN_PUPIL_SAMPLES = 3


def check_pupil_samples(geometry: Geometry, sampling: Sampling) -> None:
    """Raise ``ValueError`` when the pupil spans fewer than :data:`MIN_PUPIL_SAMPLES` OTF
    pixels (the pupil pixel is ``wavelength * focal_length / (n * pixel_pitch)``)."""
    pixel = sampling.pupil_pixel
    samples = 2 * geometry.pupil_radius / pixel
    if samples * (1 + 1e-9) < MIN_PUPIL_SAMPLES:  # 2R n p / (lambda F) rounds below 3
        raise ValueError(
            f"the pupil spans {samples:.3g} OTF pixels across 2R = {2 * geometry.pupil_radius:g}"
            f" m (pupil pixel {pixel:.3g} m = wavelength * focal length / (n * pixel pitch)); "
            f"a retrieval needs at least {MIN_PUPIL_SAMPLES}: use a larger frame or a finer "
            "detector pitch"
        )


@dataclass(frozen=True)
class Retrieval:
    """A retrieved wavefront map on its own pupil grid.

    Attributes
    ----------
    wfe : ndarray
        Wavefront error in metres, piston removed over ``mask``, NaN outside it.
    mask : ndarray of bool
        Main pupil support on the map grid.
    field : ndarray of complex
        The complex map whose phase gave the WFE: the crossed OTF lobe read at pupil
        coordinates (OTF normalised to 1 at the origin, zero outside the ``R + r`` cut) for
        the plain and phase-shifting methods, the deconvolved pupil field for "deconvolve" and
        "phase-shift-deconvolve".
    x, y : ndarray
        Pupil coordinates (m) of the map columns and rows; the origin is the main pupil centre.
        They are exact even when the baseline is not a whole number of OTF pixels.
    wavelength : float
        Wavelength (m) the phase was converted with.
    method : str
        The method that made this map, one of :data:`METHODS` (``"plain"``: eq. 17): the
        requested one, or its plain counterpart (:data:`FALLBACKS`) where the deconvolution
        was not kept.
    unwrap : str
        Unwrapping actually applied (``"none"``, ``"quality"`` or ``"least-squares"``).
    data_residual, plain_residual : float or None
        Deconvolving methods: the relative data residual ``||A U - L|| / ||L||`` of the
        deconvolved field and of the plain estimate, in the solver's chosen model of the
        instrument; ``None`` for the plain methods.
    fell_back : bool
        True when the deconvolution was not kept (its estimated error exceeds the plain
        map's): the map, mask, coordinates and ``method`` are then the plain method's, and a
        :class:`DeconvolutionWarning` was issued.
    regularization : float or None
        Deconvolving methods: the Tikhonov weight ``tau`` the solver used (the rule's choice
        for ``"auto"`` and ``"discrepancy"``); ``None`` for the plain methods.
    requested_method : str or None
        The method asked for (``None`` where a caller built the record without it); it
        differs from ``method`` exactly when the retrieval fell back.
    acceptance : Acceptance or None
        Deconvolving methods: the guard's verdict (kept or not, why, misfit, noise floor, the
        maps' estimated errors, what made the interior); ``None`` for the plain methods.
    calibration : KernelFit or None
        Deconvolving methods with ``self_calibration``: the reference kernel fitted to the
        retriever's first frame (centre, radius, edge; :mod:`.reference.kernel_fit`) and used
        for this map; ``None`` where none was fitted (a plain method, a pixel-centre model,
        or ``self_calibration=False``).
    apodization : float
        The Tukey fraction the frame was tapered by (``apodization="auto"``'s choice).
    """

    wfe: np.ndarray
    mask: np.ndarray
    field: np.ndarray
    x: np.ndarray
    y: np.ndarray
    wavelength: float
    method: str
    unwrap: str
    data_residual: float | None = None
    plain_residual: float | None = None
    fell_back: bool = False
    regularization: float | None = None
    requested_method: str | None = None
    acceptance: Acceptance | None = None
    calibration: KernelFit | None = None
    apodization: float = 0.0

    @property
    def pixel(self) -> float:
        """Map pixel in metres."""
        return float(self.x[1] - self.x[0])

    @property
    def center(self) -> tuple[float, float]:
        """0-based fractional ``(y, x)`` position of the pupil origin in the map."""
        return (-self.y[0] / self.pixel, -self.x[0] / self.pixel)

    @property
    def modulus(self) -> np.ndarray:
        """Modulus of ``field`` scaled to 1 at its maximum: a quality map (low = unreliable
        phase; for "deconvolve", the retrieved pupil amplitude)."""
        modulus = np.abs(self.field)
        return modulus / modulus.max()


class HeaderGeometryWarning(UserWarning):
    """The reference kernel fitted to the frame puts the baseline or the reference radius
    away from the header's: the map uses the fitted values (``Retrieval.calibration``)."""


class DeconvolutionWarning(UserWarning):
    """The deconvolved map was not kept: its estimated error exceeds the plain map's (see
    :meth:`~tiwfs.optics.retrieval.acceptance.AcceptanceGuard.judge`).  The
    :class:`Retrieval` records it too (``fell_back``, ``method``, ``acceptance``)."""


class PlainSolver:
    """The plain method's solver: the lobe is the map, its phase the WFE (eq. 17).

    Eq. 16 takes the reference disk for a Dirac, so the phase is blurred by ``r`` near the rim
    and the segment edges.

    Parameters
    ----------
    grid : LobeGrid
        The lobe's lags (no cut margin).
    options : RetrievalOptions
        ``support`` (default a disk of radius ``R``) masks the map.
    """

    #: Pixels added to the ``R + r`` cut radius: none for eq. 15's cut.
    cut_margin = 0.0

    def __init__(self, grid: LobeGrid, options: RetrievalOptions) -> None:
        support = options.support or CircularPupil(grid.geometry.pupil_radius)
        self.x, self.y = grid.x, grid.y
        self.mask = support.inside(self.x[None, :], self.y[:, None]) & grid.cut
        if not self.mask.any():
            raise ValueError("the main pupil support is empty on the retrieval grid")

    def field(self, lobe: np.ndarray, powers: tuple[float, float] | None) -> np.ndarray:
        """The lobe itself (its ``powers`` are not needed)."""
        return lobe


#: What a retriever reads: one frame, or a phase-stepped set (a ``(K, n, n)`` cube or K frames).
Frames = Frame | np.ndarray | Sequence[Frame | np.ndarray]

#: Method name -> (lobe source, solver): the names FITS headers and JSON reports record.
METHODS = {
    "plain": (FrameLobe, PlainSolver),
    "deconvolve": (FrameLobe, DeconvolutionSolver),
    "phase-shift": (PhaseSteppedLobe, PlainSolver),
    "phase-shift-deconvolve": (PhaseSteppedLobe, DeconvolutionSolver),
}
#: Deconvolving method -> the method whose map the guard returns when it does not keep its own.
FALLBACKS = {"deconvolve": "plain", "phase-shift-deconvolve": "phase-shift"}


class Retriever:
    """Crossed-OTF retrieval by one method for one geometry, reusable over many frames.

    Parameters
    ----------
    geometry : Geometry
        Pupil and reference radii and baseline: ``B > 3R + r`` for one frame (eq. 14),
        ``B > R + r`` for a phase-stepped set.
    sampling : Sampling
        Frame size, wavelength, focal length and detector pitch.
    method : str
        One of :data:`METHODS`: ``"plain"`` (eq. 17 on one frame), ``"deconvolve"`` (eq. 15
        solved on the support), ``"phase-shift"`` (eq. 17 on a phase-stepped set) or
        ``"phase-shift-deconvolve"`` (both).
    steps : sequence of float, optional
        The phase-shift methods' known reference-arm phase steps (radians), one per frame;
        ``None`` for the single-frame methods.
    optical_axis : tuple of float, optional
        0-based ``(y, x)`` frame position of the optical axis, fractional allowed; default the
        FFT centre ``(n // 2, n // 2)``.
    options : RetrievalOptions, optional
        Support, unwrapping, apodization and the solver's and phase shifting's settings.
    **settings
        Fields of :class:`~tiwfs.optics.retrieval.options.RetrievalOptions` that replace those
        of ``options`` (``Retriever(g, s, unwrap="none")``).

    Attributes
    ----------
    source : FrameLobe or PhaseSteppedLobe
        Reads the lobe from the frames.
    solver : PlainSolver or DeconvolutionSolver
        Turns the lobe into the map (the deconvolution's ``last_iterations`` and
        ``last_regularization`` describe the last retrieval).
    mask, x, y : ndarray
        The map's support and pupil coordinates (m), from the solver's grid.
    optical_axis : tuple of float
        The optical axis used, 0-based ``(y, x)``.
    method : str
    options : RetrievalOptions
        The options after ``settings`` were applied.
    """

    def __init__(
        self,
        geometry: Geometry,
        sampling: Sampling,
        method: str = "plain",
        *,
        steps: Sequence[float] | np.ndarray | None = None,
        optical_axis: tuple[float, float] | None = None,
        options: RetrievalOptions | None = None,
        **settings,
    ) -> None:
        if method not in METHODS:
            raise ValueError(f"method must be one of {tuple(METHODS)}, got {method!r}")
        options = replace(options or RetrievalOptions(), **settings)
        source_type, solver_type = METHODS[method]
        stepped = source_type is PhaseSteppedLobe
        if stepped == (steps is None):
            needs = "the phase steps (steps=...)" if stepped else "one frame: steps=None"
            raise ValueError(f"method {method!r} takes {needs}, got steps={steps!r}")
        self.steps = steps
        source_type.check_geometry(geometry, sampling, options.allow_overlap)
        check_pupil_samples(geometry, sampling)
        # "auto" tapers nothing until a frame leaks (retrieve).
        self.apodization = 0.0 if options.apodization == "auto" else float(options.apodization)
        grid = LobeGrid(geometry, sampling, optical_axis, solver_type.cut_margin, self.apodization)
        if stepped:
            self.source = PhaseSteppedLobe(
                grid, steps, options.normalise_flux, options.max_condition, options.workers
            )
        else:
            self.source = FrameLobe(grid, options.workers)
        self.solver = solver_type(grid, options)
        self.fringe_check = FringeCheck(grid, self.source)
        if (
            solver_type is DeconvolutionSolver
            and options.regularization == "discrepancy"
            and not self.fringe_check.rows.size
        ):
            raise ValueError(
                "regularization='discrepancy' needs OTF lags of noise alone to measure the "
                f"noise energy, and this {sampling.n}-pixel frame has none beside the lobes "
                "and the central term: use a larger frame or regularization='auto'"
            )
        # The guard's fallback: the plain map on the same lobe grid.
        self.fallback = None if solver_type is PlainSolver else PlainSolver(grid, options)
        self.geometry, self.sampling = geometry, sampling
        self.method, self.options = method, options
        self.optical_axis = grid.optical_axis
        self.mask, self.x, self.y = self.solver.mask, self.solver.x, self.solver.y

    @classmethod
    def for_frame(cls, frame: Frame, method: str = "plain", **keywords) -> Retriever:
        """A single-frame retriever for the geometry, sampling, optical axis and main-pupil
        support a frame carries; ``keywords`` as for the constructor (``options`` and its
        fields; a ``support`` given there replaces the frame's)."""
        return cls(
            frame.geometry,
            frame.sampling,
            method,
            optical_axis=frame.optical_axis,
            **_with_support(frame, keywords),
        )

    @classmethod
    def for_frames(
        cls,
        frames: Sequence[Frame],
        steps: Sequence[float] | np.ndarray,
        method: str = "phase-shift",
        **keywords,
    ) -> Retriever:
        """A phase-shift retriever for the geometry, sampling and optical axis a set of frames
        shares; ``frames`` and ``steps`` are what :func:`tiwfs.optics.io.fits_io.read_frame_cube`
        returns, ``keywords`` as for the constructor (the frames' support unless one is
        given)."""
        check_frame_set(frames, steps)
        first = frames[0]
        return cls(
            first.geometry,
            first.sampling,
            method,
            steps=steps,
            optical_axis=first.optical_axis,
            **_with_support(first, keywords),
        )

    def spectrum(self, frames: Frames) -> tuple[np.ndarray, float]:
        """The source's spectrum of a frame (or phase-stepped set) and its flux ``OTF(0)``."""
        return self.source.spectrum(frames)

    def lobe_from_spectrum(self, spectrum: np.ndarray, total: float) -> np.ndarray:
        """The crossed lobe read from :meth:`spectrum`'s output, normalised to ``OTF(0) = 1``."""
        return self.source.lobe(spectrum, total)

    def lobe(self, frames: Frames) -> np.ndarray:
        """The crossed lobe (eq. 15 without its real factors) on the source's grid."""
        return self.source.lobe(*self.source.spectrum(frames))

    def retrieve(self, frames: Frames) -> Retrieval:
        """Retrieve the WFE of one frame, or of a phase-stepped set (a ``(K, n, n)`` cube or K
        frames in step order): lobe, solver, unwrapping and piston removal.  A kernel fit (kept, or
        on trial one not kept nor on a bound) that finds the reference over ``FOLLOW_SHIFT_PIXELS``
        from the header's baseline reads the lobe again there, once; a trial not kept there goes
        back to the header.  :class:`HeaderGeometryWarning` names the cards a fit contradicts; a fit
        on a bound raises ``ValueError`` (not kept: ``untrusted_fit_note``).
        ``apodization="auto"``: a first frame that leaks (``truncation_leakage``) tapers."""
        spectrum, total = self.source.spectrum(frames)
        if self.options.apodization == "auto" and self.fallback and not self.leak_judged:
            self.leak_judged = True  # the first frame decides, as for the model's choice
            data = frames.data if isinstance(frames, Frame) else frames
            if truncation_leakage(spectrum, self.source, self.fringe_check.rows, data) > 0:
                self.finite_detector = True
                self._rebuild(self.geometry, replace(self.options, apodization=AUTO_TAPER))
                return self.retrieve(frames)
        result = self.retrieve_lobe(spectrum, total, self.source.lobe(spectrum, total), frames)
        fit = result.calibration
        if fit is not None and fit.refusal() is not None:
            raise ValueError(fit.refusal())
        untrusted = None if fit is not None else getattr(self.solver, "untrusted_calibration", None)
        moved = fit or (untrusted if untrusted and untrusted.refusal() is None else None)
        if moved is not None and moved.shift_pixels > FOLLOW_SHIFT_PIXELS and not self.followed:
            # A reference that far off misfits the lobe cut at the header's baseline, whatever
            # its kernel (val22: BASELINE 1 % off, 3.8 pupil pixels, the right one discarded).
            self._follow(moved, trial=fit is None)
            return self.retrieve(frames)
        if fit is None and self.on_trial is not None:  # not trusted there either: the header
            self._rebuild(self.on_trial, self.options)
            self.on_trial = None
            return self.retrieve(frames)
        note = fit.header_note() if fit is not None else untrusted_fit_note(self.solver, result)
        if note is not None:
            warnings.warn(note, HeaderGeometryWarning, stacklevel=2)
        return result

    #: Whether this retriever was rebuilt at a fitted baseline (:meth:`retrieve`).
    followed = False
    #: Whether ``apodization="auto"`` has judged a frame (the first one decides).
    leak_judged = False
    #: Whether that frame leaked (``kernel_fit.for_finite_detector``).
    finite_detector = False

    def _rebuild(self, geometry: Geometry, options: RetrievalOptions) -> None:
        """Rebuild in place on another geometry or options (the same method and axis)."""
        rebuilt = Retriever(
            geometry,
            self.sampling,
            self.method,
            steps=self.steps,
            optical_axis=self.optical_axis,
            options=options,
        )
        self.__dict__.update(rebuilt.__dict__)
        if self.finite_detector and isinstance(self.solver, DeconvolutionSolver):
            for_finite_detector(self.solver)

    on_trial: Geometry | None = None  #: The header, while a fit not kept is tried.

    def _follow(self, fit: KernelFit, trial: bool = False) -> None:
        """Rebuild on the fitted baseline and reference radius, keeping the header's for the
        report (the rebuilt solver fits again, from there) and, on ``trial``, to go back to."""
        header = self.geometry
        self.on_trial = header if trial else None
        geometry = replace(
            header,
            baseline=fit.baseline,
            baseline_angle=fit.baseline_angle,
            reference_radius=fit.radius,
        )
        self._rebuild(geometry, self.options)
        self.followed = True
        self.solver.header_reference = (header.baseline_vector, header.reference_radius)

    def retrieve_lobe(
        self, spectrum: np.ndarray, total: float, lobe: np.ndarray, frames: Frames
    ) -> Retrieval:
        """Finish a retrieval from a :meth:`spectrum` of ``frames`` and its lobe, computed once
        (a caller that also needs the lobe, e.g. for the fringe visibility, pays one FFT).

        Raises ``ValueError`` when the lobe is noise alone (no measurable fringes, see
        :class:`~tiwfs.optics.retrieval.instrument_model.FringeCheck`)."""
        # The Wiener weight reads the powers the check measured on the rows of noise alone (the
        # source's also cross the central term and twin lobe for a baseline mostly along y).
        powers = self.fringe_check(spectrum, total, lobe, frames)
        noise = None
        if self.fallback is not None and powers is not None:
            noise = self.source.noise_lobe(spectrum, total, self.fringe_check.rows)
            # The self-calibration's noise floor reads it too (kernel_fit.explained_by_noise).
            self.solver.noise_sample = noise
        field = self.solver.field(lobe, powers)
        if self.fallback is None:
            return self._finish(field, self.solver, self.method)
        verdict = self.solver.judge(noise)
        if verdict.kept:
            result = self._finish(field, self.solver, self.method)
        else:
            warnings.warn(
                f"deconvolution not kept: {verdict.reason}; returning the "
                f"{FALLBACKS[self.method]} map",
                DeconvolutionWarning,
                stacklevel=2,
            )
            result = replace(
                self._finish(lobe, self.fallback, FALLBACKS[self.method]), fell_back=True
            )
        return replace(
            result,
            data_residual=verdict.data_residual,
            plain_residual=verdict.plain_residual,
            regularization=self.solver.last_regularization,
            requested_method=self.method,
            acceptance=verdict,
            calibration=self.solver.calibration,
        )

    def _finish(self, field: np.ndarray, solver, method: str) -> Retrieval:
        """The retrieval of a complex map on ``solver``'s grid, made by ``method``."""
        retrieval = field_to_retrieval(
            field,
            solver.mask,
            solver.x,
            solver.y,
            self.sampling.wavelength,
            method,
            self.options.unwrap,
        )
        return replace(retrieval, apodization=self.apodization)


def _with_support(frame: Frame, keywords: dict) -> dict:
    """``keywords`` with the frame's recorded main-pupil support, unless they name one."""
    options = keywords.get("options")
    if "support" in keywords or (options is not None and options.support is not None):
        return keywords
    return {**keywords, "support": frame.aperture}


def field_to_retrieval(
    field: np.ndarray,
    mask: np.ndarray,
    x: np.ndarray,
    y: np.ndarray,
    wavelength: float,
    method: str,
    unwrap: str,
) -> Retrieval:
    """Phase of a complex map -> unwrapped WFE in metres, piston removed over ``mask``."""
    # The angle in double precision: a single-precision pi rounds above pi.
    phase, used = unwrap_phase(np.angle(field.astype(np.complex128)), mask, unwrap)
    wfe = phase * (wavelength / (2 * np.pi))
    wfe = np.where(mask, wfe - wfe[mask].mean(), np.nan)
    return Retrieval(wfe, mask, field, x, y, wavelength, method, used, requested_method=method)
