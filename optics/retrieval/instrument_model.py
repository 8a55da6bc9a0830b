"""The deconvolution's models of the instrument (how a model samples the reference and the
support's edge, what the frame's taper does to the lobe) and what a frame's noise allows
(:class:`FringeCheck`, :func:`truncation_leakage`).

:class:`~tiwfs.optics.retrieval.deconvolution.DeconvolutionSolver` holds one :class:`KernelModel`
per candidate sampling (:data:`SAMPLINGS` for ``oversample="auto"``): its unknown pixels, its
padded grid and filters, and the spectra of its reference kernel.  A frame taper (the
``apodization`` of :class:`~tiwfs.optics.retrieval.options.RetrievalOptions`) convolves the
lobe with the taper's spectrum, :func:`taper_blur`, which the solver folds into every kernel;
the map is read through the taper's square root (:func:`field_taper`, :func:`through_taper`).
:func:`inner_region` and :func:`phase_differences` measure a solution against the plain
estimate for the solver's guard.  Only the known geometry and sampling enter here.

**The band-limited reference** (``oversample="band"``, :func:`band_limited_kernel`): what
a detector of finite extent sees.
A detector of ``n`` pixels of pitch ``p`` holds a field of view ``n p``: the frame's DFT is the
OTF convolved with the transform of that window, a sinc one pupil pixel
``delta = lambda F / (n p)`` wide, i.e. the OTF low-passed to the band ``|f| < 1 / (2 delta)``
of its lag-frequencies and sampled at ``delta``, at Nyquist.  The crossed lobe is then
exactly ``L[m] = sum_q U_b[q] k_b[q - m]`` with ``U_b`` the samples of the band-limited main
field and ``k_b`` those of the band-limited reference: the reference disk's continuous
spectrum ``K(f)`` kept inside the band, nothing aliased (docs/methods.md §2.5).  The
exact-area model (``oversample="exact"``) is instead the periodic transform of a pixel-box
field: its kernel spectrum carries the aliases ``sum_j sinc(delta (f + j / delta)) K(f + j /
delta)``, which differ from a finite detector's most where ``K`` is small, near its zeros, and
there the solution amplifies the difference into rings (HCIPy's frames: 0.0067 waves RMS
converged, against 0.0023 with this kernel).

:func:`band_limited_kernel` samples ``k_b`` on the kernel box, for a disk (optionally
obscured) of any centre and radius and an optional Gaussian softening of its edge (the
``edge_variance`` of :class:`~tiwfs.optics.retrieval.reference.kernel_report.KernelParameters`, an
edge profile), all continuous in the parameters, so that they can be fitted to the frame.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import scipy.fft as sfft
from scipy import ndimage
from scipy.special import j1

from tiwfs.optics.io.frame import Frame
from tiwfs.optics.pupil.apertures import Aperture, CircularPupil, farther_than
from tiwfs.optics.retrieval.fft_plans import (
    CirculantFilter,
    effective_samples,
    fast_length,
    noise_correlation,
    pair_counts,
)
from tiwfs.optics.retrieval.lobe_sources import FrameLobe, LobeGrid, PhaseSteppedLobe, lobe_powers

#: The candidate samplings of the reference (and of the support's edge pixels) that
#: ``oversample="auto"`` chooses from per frame: pixel centres (the hard edges a simulator
#: draws on its grid), exact pixel-area fractions (a continuous pupil integrated over each
#: pupil pixel and transformed periodically, as a simulator's grey edges are) and the
#: band-limited disk (a continuous pupil seen by a detector of finite extent, as an
#: instrument or another simulator's matrix transform forms it;
#: :func:`band_limited_kernel`).
SAMPLINGS = (1, "exact", "band")
#: The samplings of a continuous pupil: the main field is free on an edge ring around the
#: support, and the reference's centre and radius are continuous parameters (fitted by
#: :mod:`~tiwfs.optics.retrieval.reference.kernel_fit`).
CONTINUOUS = ("exact", "band")
#: Sub-pixels per axis that find the pixels a support's edge touches in the exact model.
EDGE_SAMPLES = 8


def with_edge_ring(touched: np.ndarray, margin: float) -> np.ndarray:
    """The unknown pixels ``touched`` and every pixel within ``margin`` pixels of them.

    A continuous pupil seen through a detector of finite extent is band-limited, and the
    band-limited field of a hard edge rings past it: the continuous model leaves the field
    free on that ring.
    """
    if margin <= 0:
        return touched
    reach = int(math.floor(margin))
    offsets = np.arange(-reach, reach + 1)
    disk = offsets[None, :] ** 2 + offsets[:, None] ** 2 <= margin**2
    return ndimage.binary_dilation(touched, structure=disk)


#: Largest taper-spectrum reach (lags each side) folded into the kernel, and the fraction of
#: the spectrum's absolute sum that may fall outside the reach kept.
MAX_TAPER_REACH = 16
TAPER_TAIL = 1e-5


def inner_region(mask: np.ndarray, pixel: float, reach: float) -> np.ndarray:
    """The part of a support ``mask`` (pixels of side ``pixel``) farther than ``reach`` (m)
    from its edge: ``R - r`` for a disk and ``reach = r``, where the plain estimate has no rim
    error.  The whole mask where that part is less than half of it (segments, gaps): there
    the guard judges the whole support alone."""
    inner = farther_than(mask, pixel, reach)
    return inner if inner.sum() >= mask.sum() / 2 else mask


def phase_differences(
    field: np.ndarray, other: np.ndarray, region: np.ndarray, inner: np.ndarray
) -> tuple[float, float]:
    """RMS phase differences (waves, piston removed) of two fields over ``region`` and over
    its part ``inner`` (a subset of ``region``): one phase map serves both."""
    delta = np.angle(field[region] * other[region].conj())
    return float(np.std(delta) / (2 * np.pi)), float(np.std(delta[inner[region]]) / (2 * np.pi))


def taper_blur(grid: LobeGrid) -> tuple[np.ndarray, np.ndarray] | None:
    """Per axis ``(y, x)``, the lag kernel ``W[j] = (1/n) sum_x w[x] exp(2 pi i j (x - a) / n)``
    (``j = -J .. J``) by which a frame taper ``w`` convolves the lobe (``a`` the optical
    axis), or ``None`` without a taper.  ``J`` keeps all but :data:`TAPER_TAIL` of it."""
    if grid.taper is None:
        return None
    n = grid.sampling.n
    lags = np.arange(-MAX_TAPER_REACH, MAX_TAPER_REACH + 1)
    pixels = np.arange(n)
    weights = []
    for axis in grid.optical_axis:
        phase = np.exp(2j * np.pi * np.outer(lags, pixels - axis) / n)
        weights.append(phase @ grid.taper / n)
    spectrum = np.abs(np.fft.fft(grid.taper))
    spectrum = np.minimum(spectrum, spectrum[::-1])[: n // 2]  # |W| at lags 0 .. n/2 - 1
    tail = spectrum.sum() - np.cumsum(spectrum)
    reach = int(min(np.argmax(tail <= TAPER_TAIL * spectrum.sum()) + 1, MAX_TAPER_REACH))
    keep = slice(MAX_TAPER_REACH - reach, MAX_TAPER_REACH + reach + 1)
    return weights[0][keep], weights[1][keep]


def field_taper(grid: LobeGrid) -> tuple[np.ndarray, np.ndarray] | None:
    """Per axis ``(y, x)``, the transfer function (over ``n`` pupil-pixel frequencies, FFT
    order) of the lag kernel ``V`` of the taper's square root ``v = sqrt(w)``, by the formula
    of :func:`taper_blur`; ``None`` without a taper.

    The tapered frame's cross term is ``(v E_U)(v E_ref)^*``: its lobe is the correlation
    of the main field seen through ``v`` (``V (*) U``) with the reference seen alike, and
    ``V (*) V = W``.  The solver carries all of ``W`` in its kernel and solves for ``U``,
    the field of the detector's sharp band, whose hard edge rings at the band's edge
    frequency (Gibbs) across the whole pupil; the map is read through ``V``
    (:func:`through_taper`), the band rolled off as the tapered frame measures it.
    """
    if grid.taper is None:
        return None
    n = grid.sampling.n
    lags = np.fft.fftfreq(n, 1 / n)  # signed lags, FFT order
    spectrum = np.fft.ifft(np.sqrt(grid.taper))  # (1/n) sum_x v[x] exp(2 pi i j x / n)
    # The optical axis a need not be a whole pixel: V[j] carries exp(-2 pi i j a / n) for the
    # signed lag j, not for j mod n.
    return tuple(
        np.fft.fft(spectrum * np.exp(-2j * np.pi * lags * axis / n)) for axis in grid.optical_axis
    )


def through_taper(field: np.ndarray, responses: tuple[np.ndarray, np.ndarray]) -> np.ndarray:
    """``V (*) U`` of a field on the solver's output grid (``V[j]`` summed over all lags,
    circularly over ``n`` pupil pixels, more than the grid holds), ``responses`` from
    :func:`field_taper`; cropped back to the grid."""
    out = field
    for axis, response in enumerate(responses):
        shape = [1, 1]
        shape[axis] = response.size
        spectrum = sfft.fft(out, n=response.size, axis=axis, workers=1)
        out = sfft.ifft(spectrum * response.reshape(shape), axis=axis, workers=1)
        out = out[: field.shape[0]] if axis == 0 else out[:, : field.shape[1]]
    return out.astype(field.dtype)


def blur_kernel(kernel: np.ndarray, blur: tuple[np.ndarray, np.ndarray]) -> np.ndarray:
    """The kernel of a tapered frame: the lobe ``W (*) (U * k)`` is ``U * k'`` with
    ``k'[n] = sum_j W[j] k[n + j]`` along each axis, ``blur`` the ``(y, x)`` lag kernels
    :func:`taper_blur` gives (complex where the optical axis is off the taper's centre)."""
    blurred = kernel.astype(complex)
    for axis, weights in zip((0, 1), blur, strict=True):
        # scipy correlates complex arrays by four real correlations, conjugating complex
        # weights (numpy.correlate's convention): conj() gives the sum above.
        blurred = ndimage.correlate1d(blurred, weights.conj(), axis, mode="constant")
    return blurred


@dataclass
class KernelModel:
    """One model of the instrument for the solver: how the reference and the support's edge
    are sampled, the unknown pixels and the kernel's spectra on the padded grid.

    Attributes
    ----------
    sampling : int or "exact"
        The :func:`~tiwfs.optics.pupil.apertures.transmission` sampling of the reference kernel.
    unknown : ndarray of complex64
        The support projection ``P_S`` on the padded grid (1 on the unknown pixels).
    filters : CirculantFilter
        ``P_S IFFT(H FFT(.))`` on the model's padded grid (``filters.shape``).
    origin, size : tuple of int
        Where the model's box of unknowns lies in the solver's output grid, and its shape.
    kernel_box : tuple of ndarray
        The kernel's (row, column) pupil-pixel indices around ``B``.
    data_slices, start_slices
        Where the lobe goes on the padded grid as data and as the plain warm start.
    cut : ndarray of complex64
        The lobe's cut ``W`` placed as data on the padded grid (1 on the lags read).
    gain, matched_response, prediction : ndarray
        ``|K|^2``, and ``conj(K)`` and ``K`` in the filters' form (:meth:`set_kernel`; ``K``
        predicts the lobe ``A U`` through the unprojected filter).
    """

    sampling: int | str
    unknown: np.ndarray
    filters: CirculantFilter
    origin: tuple[int, int]
    size: tuple[int, int]
    kernel_box: tuple[np.ndarray, np.ndarray]
    data_slices: tuple
    start_slices: tuple
    cut: np.ndarray
    gain: np.ndarray | None = None
    matched_response: np.ndarray | None = None
    prediction: np.ndarray | None = None

    def set_kernel(self, kernel: np.ndarray, shape: tuple[int, int]) -> None:
        """Spectra of the flipped kernel on the padded grid.

        The lobe is zero outside the R + r cut, and so is the true U * k there: the whole
        padded grid is data, so A^H A is the circulant |K|^2 and costs one FFT pair.
        """
        spectrum = kernel_spectrum(kernel, shape)
        # Stored as complex64 although |K|^2 is real: numpy multiplies complex64 by complex64
        # twice as fast as by float32.
        self.gain = (np.abs(spectrum) ** 2).astype(np.complex64)
        self.matched_response = self.filters.response(spectrum.conj().astype(np.complex64))
        self.prediction = self.filters.response(spectrum.astype(np.complex64))

    def kernel_response(self, kernel: np.ndarray, shape: tuple[int, int]) -> np.ndarray:
        """Another kernel's prediction filter (``K`` in the filters' form) on this grid, e.g.
        a kernel's derivative for the self-calibration's Jacobian."""
        return self.filters.response(kernel_spectrum(kernel, shape).astype(np.complex64))


def kernel_spectrum(kernel: np.ndarray, shape: tuple[int, int]) -> np.ndarray:
    """The FFT of the flipped kernel zero-padded to ``shape``: ``A U`` is ``U``'s convolution
    with it."""
    flipped = np.zeros(shape, dtype=kernel.dtype)
    flipped[: kernel.shape[0], : kernel.shape[1]] = kernel[::-1, ::-1]
    return sfft.fft2(flipped, workers=1)


#: Pupil pixels of the band-limited kernel's tails kept each side of the disk: its spectrum
#: stops at the band edge, so its samples decay like a sinc; 2, 6 and 10 pixels gave the same
#: errors on HCIPy's frames (within 0.0001 waves).
BAND_REACH = 3
#: The kernel is synthesised on a grid this many times its box and cropped: the tails that
#: wrap round the synthesis grid are then 4 boxes away.
SYNTHESIS_FACTOR = 4


def disk_spectrum(frequency: np.ndarray, radius: float) -> np.ndarray:
    """``2 J1(2 pi r f) / (2 pi r f)``: a disk's spectrum normalised to 1 at ``f = 0``."""
    argument = 2 * np.pi * radius * frequency
    safe = np.where(argument > 0, argument, 1.0)
    return np.where(argument > 0, 2 * j1(safe) / safe, 1.0)


def check_band_reference(reference: Aperture) -> CircularPupil:
    """The reference as a disk, or ``ValueError``: the band kernel is a disk's spectrum."""
    if not isinstance(reference, CircularPupil) or reference.spider_vanes:
        raise ValueError(
            "oversample='band' needs a CircularPupil reference without spiders, got "
            f"{type(reference).__name__}"
        )
    return reference


def band_limited_kernel(
    reference: Aperture,
    ky: np.ndarray,
    kx: np.ndarray,
    pixel: float,
    edge_variance: float = 0.0,
) -> np.ndarray:
    """Samples ``k_b[n]`` on the kernel box's pupil-pixel indices ``(ky, kx)`` of the
    reference's band-limited transmission (module docstring), up to a constant factor (the
    solver normalises its kernels to unit sum).

    ``edge_variance``: the variance ``v`` (pupil pixels squared) of a Gaussian blur of the
    reference's edge, a factor ``exp(-2 pi^2 v delta^2 f^2)`` on its spectrum (negative
    values sharpen: the fit crosses zero smoothly).
    """
    disk = check_band_reference(reference)
    size = fast_length(SYNTHESIS_FACTOR * max(ky.size, kx.size))
    frequency = np.fft.fftfreq(size, d=pixel)  # exactly the band, [-1/2d, 1/2d)
    fx, fy = frequency[None, :], frequency[:, None]
    rho = np.hypot(fx, fy)
    spectrum = np.pi * disk.radius**2 * disk_spectrum(rho, disk.radius)
    if disk.obscuration_radius > 0:
        obscuration = disk.obscuration_radius
        spectrum = spectrum - np.pi * obscuration**2 * disk_spectrum(rho, obscuration)
    spectrum = spectrum * np.exp(-2 * np.pi**2 * edge_variance * (pixel * rho) ** 2)
    # Centre the disk on the box: the integer part of its centre by the crop, the fraction by
    # a phase ramp.
    cx, cy = disk.center[0] / pixel, disk.center[1] / pixel
    nx, ny = round(cx), round(cy)
    ramp = np.exp(-2j * np.pi * pixel * (fx * (cx - nx) + fy * (cy - ny)))
    # Real but for the unpaired Nyquist row and column, whose imaginary part is dropped.
    samples = np.fft.ifft2(spectrum * ramp).real
    return samples[np.ix_((ky - ny) % size, (kx - nx) % size)]


#: The Tukey fraction ``apodization="auto"`` tapers a frame by where its truncation leaks
#: into the lobe: on HCIPy's and POPPY's frames of 7 geometries it halved the noiseless
#: deconvolution's error where the leak was largest (0.0028 to 0.0011-0.0015 waves,
#: benchmarks/bench_geometry_study.py) and kept the others within 0.0002 of their untapered
#: errors.
AUTO_TAPER = 0.5
#: Standard deviations of the difference between the box's power outside the cut and the
#: noise-only power (:func:`~tiwfs.optics.retrieval.fft_plans.effective_samples` counts what
#: each mean averages) by which the first must exceed the second to count as leakage, and
#: the leak (relative to the lobe's amplitude) below which it is single precision's rounding
#: (10x the 1e-6 of a noiseless frame's lobe).
LEAK_SIGMAS = 5.0
LEAK_FLOOR = 1e-5


def leak_sample_masks(source: FrameLobe, noise_rows: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The leak test's two sets of lags as masks on the source's spectrum: the lobe's box
    outside its cut (3 pixels beyond ``R + r``) and outside the central term's support (3
    pixels beyond ``2R`` of the origin, which an oblique baseline's box corners reach), and
    the rows of noise alone (``noise_rows``).

    Parameters
    ----------
    source : FrameLobe
        The frame's lobe source (its grid and gather).
    noise_rows : ndarray of int
        Spectrum rows that hold noise alone.

    Returns
    -------
    outside, noise : ndarray of bool, the spectrum's shape (``outside`` may be empty)
    """
    grid = source.grid
    pixel = grid.sampling.pupil_pixel
    bx, by = grid.geometry.baseline_vector
    beyond_cut = np.hypot(grid.x[None, :], grid.y[:, None]) > grid.geometry.lobe_radius + 3 * pixel
    beyond_central = np.hypot(grid.x[None, :] - bx, grid.y[:, None] - by) > (
        2 * grid.geometry.pupil_radius + 3 * pixel
    )
    shape = (grid.sampling.n, source.columns.stop - source.columns.start)
    outside, noise = np.zeros(shape, dtype=bool), np.zeros(shape, dtype=bool)
    np.put(outside, source.gather[beyond_cut & beyond_central], True)
    noise[noise_rows] = True
    return outside, noise


def truncation_leakage(
    spectrum: np.ndarray,
    source: FrameLobe | PhaseSteppedLobe,
    noise_rows: np.ndarray,
    data: np.ndarray,
) -> float:
    """The central term's leak into the lobe of a frame whose detector cuts the PSF wings,
    as an RMS amplitude relative to the lobe's (0 where the noise explains it).

    A frame's DFT is the OTF convolved with the transform of the detector's window: where
    the PSF is not periodic over the frame (another simulator's matrix transform, a real
    detector) the central term, ``(R / r)^2`` times the lobe, leaks into the lags around
    it.  The lobe's box of lags holds, outside the cut and the central term's support
    (:func:`leak_sample_masks`), no OTF at all: its power is that leak plus the noise, whose
    power the rows of noise alone measure; the excess is the leak, significant where it
    exceeds :data:`LEAK_SIGMAS` standard deviations of the two means' difference, each mean
    worth :func:`~tiwfs.optics.retrieval.fft_plans.effective_samples` of the frame's photon
    noise.

    Parameters
    ----------
    spectrum : ndarray
        The source's :meth:`~tiwfs.optics.retrieval.lobe_sources.FrameLobe.spectrum`.
    source : FrameLobe or PhaseSteppedLobe
        The lobe's source; phase-stepped sets cancel the central term (0).
    noise_rows : ndarray of int
        Spectrum rows of noise alone (``FringeCheck.rows``).
    data : ndarray
        The frame, whose counts estimate its photon noise's variance.

    Returns
    -------
    float
        The leak's RMS amplitude over the lobe's, or 0.
    """
    if not isinstance(source, FrameLobe) or noise_rows.size == 0:
        return 0.0  # phase-stepped sets cancel the central term; no rows of noise alone
    outside, noise = leak_sample_masks(source, noise_rows)
    if not outside.any():
        return 0.0
    box = spectrum.ravel()[source.gather]
    lobe_power, noise_power = lobe_powers(spectrum, 1.0, box, source.grid.cut, noise_rows)
    corner_power = float(np.mean(np.abs(spectrum[outside]) ** 2))
    correlation = noise_correlation(source.noise_variance(data), spectrum.shape[1])
    spread = math.sqrt(
        sum(1 / effective_samples(pair_counts(s), correlation) for s in (outside, noise))
    )
    excess = corner_power - noise_power * (1 + LEAK_SIGMAS * spread)
    leak = math.sqrt(max(corner_power - noise_power, 0.0) / lobe_power)
    return leak if excess > 0 and leak > LEAK_FLOOR else 0.0


#: Standard deviations of the difference between the lobe's mean power and the noise-only
#: power by which the first must exceed the second.  Without fringes the cut holds noise
#: alone, and a frame's photon noise is correlated across lags (a PSF in a few pixels): the
#: two means scatter like ``N_eff`` independent samples each (``effective_samples``: 4.7
#: for the 1 792-lag cut, 18 for the rows, on a 256^2 frame at 1e8 photons), not like ``N``.
#: The old limit ``1 + 5 / sqrt(N)`` passed 11 of 30 frames with the reference arm closed;
#: the limit counted per frame (3.6) passed none of 200 (max ratio 3.5 at 1e10 photons).
FRINGE_SIGMAS = 5.0


def _rows_of_noise_alone(grid: LobeGrid, noise_rows: np.ndarray) -> np.ndarray:
    """``noise_rows`` without those the central term or the conjugate lobe also reach.

    The lobe's columns cross the central term (lags within ``2R``) and the twin lobe at
    ``+B`` when the baseline is mostly along y; those rows hold light, not noise.
    """
    n = grid.sampling.n
    near_lobe = np.ones(n, dtype=bool)
    near_lobe[noise_rows] = False
    lags = (np.arange(n) + n // 2) % n - n // 2
    reach = math.ceil(2 * grid.geometry.pupil_radius / grid.sampling.pupil_pixel) + 2
    lit = near_lobe | near_lobe[(-np.arange(n)) % n] | (np.abs(lags) <= reach)
    return np.flatnonzero(~lit)


class FringeCheck:
    """Refuses a lobe that is noise alone: no measurable fringes.

    The lobe's mean power per sample inside its cut must exceed the noise-only power (on
    ``noise_rows`` without those the central term or the twin lobe reach) by
    :data:`FRINGE_SIGMAS` standard deviations of their difference,
    ``1 + FRINGE_SIGMAS sqrt(1 / N_eff(cut) + 1 / N_eff(rows))``, each ``N_eff`` counted from
    the frame's photon noise.  That limit lies between its value for independent samples
    (``least``) and for one sample per set (``most``): a frame outside those bounds costs two
    mean powers; one between them also its noise correlation (an FFT of the frame).  A source
    without rows of noise alone (a lobe that fills the spectrum's rows) is not checked.

    Parameters
    ----------
    grid : LobeGrid
        The lobe's lags and cut.
    source : FrameLobe or PhaseSteppedLobe
        The lobe's source (its noise rows, gather and noise-variance map).
    """

    def __init__(self, grid: LobeGrid, source: FrameLobe | PhaseSteppedLobe) -> None:
        self.cut, self.source = grid.cut, source
        self.rows = _rows_of_noise_alone(grid, source.noise_rows)
        width = (
            grid.lag_x.size
            if isinstance(source, PhaseSteppedLobe)
            else (source.columns.stop - source.columns.start)
        )
        cut, rows = np.zeros((grid.sampling.n, width)), np.zeros((grid.sampling.n, width))
        np.put(cut, source.gather[grid.cut], 1.0)
        rows[self.rows] = 1.0
        self.pairs = (pair_counts(cut), pair_counts(rows))
        self.least = 1 + FRINGE_SIGMAS * math.sqrt(1 / cut.sum() + 1 / max(rows.sum(), 1.0))
        self.most = 1 + FRINGE_SIGMAS * math.sqrt(2)

    def limit(self, frames: Frame | np.ndarray | Sequence[Frame | np.ndarray]) -> float:
        """The limit on the lobe-to-noise power ratio for these frames' photon noise."""
        variance = self.source.noise_variance(frames)
        correlation = noise_correlation(variance, self.pairs[0].shape[1] // 2)
        spread = sum(1 / effective_samples(pairs, correlation) for pairs in self.pairs)
        return 1 + FRINGE_SIGMAS * math.sqrt(spread)

    def __call__(
        self,
        spectrum: np.ndarray,
        total: float,
        lobe: np.ndarray,
        frames: Frame | np.ndarray | Sequence[Frame | np.ndarray],
    ) -> tuple[float, float] | None:
        """Raise ``ValueError`` when the lobe's power does not exceed the noise's; else the
        two powers of :func:`~tiwfs.optics.retrieval.lobe_sources.lobe_powers` (``None``
        where nothing is checked), which the deconvolution's Wiener weight reads too.
        ``frames``: what ``spectrum`` was made of."""
        if self.rows.size == 0:
            return None
        signal, noise = lobe_powers(spectrum, total, lobe, self.cut, self.rows)
        limit = self.least
        if limit * noise < signal <= self.most * noise:
            limit = self.limit(frames)
        if not signal > limit * noise:
            raise ValueError(
                f"the frame shows no measurable fringes: the crossed lobe's power per sample, "
                f"{signal:.3g}, is not above {limit:.3g} times the noise-only power, "
                f"{noise:.3g} ({FRINGE_SIGMAS:g} standard deviations of noise alone, counting "
                "its correlated samples); is the reference arm open and the geometry "
                "(BASELINE, BASEANGL, CRPIX) right?"
            )
        return signal, noise
