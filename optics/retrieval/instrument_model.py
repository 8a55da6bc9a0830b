"""The deconvolution's models of the instrument: how a model samples the reference and the
support's edge, and what the frame's taper does to the lobe.

:class:`~tiwfs.optics.retrieval.deconvolution.DeconvolutionSolver` holds one :class:`KernelModel`
per candidate sampling (:data:`SAMPLINGS` for ``oversample="auto"``): its unknown pixels, its
padded grid and filters, and the spectra of its reference kernel.  A frame taper (the
``apodization`` of :class:`~tiwfs.optics.retrieval.options.RetrievalOptions`) convolves the
lobe with the taper's spectrum, :func:`taper_blur`, which the solver folds into every kernel.
:func:`inner_region` and :func:`phase_differences` measure a solution against the plain
estimate for the solver's guard.  Only the known geometry and sampling enter here.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import scipy.fft as sfft
from scipy import ndimage

from tiwfs.optics.retrieval.fft_plans import CirculantFilter
from tiwfs.optics.retrieval.lobe_sources import LobeGrid

#: The candidate samplings of the reference (and of the support's edge pixels) that
#: ``oversample="auto"`` chooses from per frame: pixel centres (the hard edges a simulator
#: draws on its grid), exact pixel-area fractions (a continuous pupil integrated over each
#: pupil pixel and transformed periodically, as a simulator's grey edges are) and the
#: band-limited disk (a continuous pupil seen by a detector of finite extent, as an
#: instrument or another simulator's matrix transform forms it;
#: :mod:`~tiwfs.optics.retrieval.band_kernel`).
SAMPLINGS = (1, "exact", "band")
#: The samplings of a continuous pupil: the main field is free on an edge ring around the
#: support, and the reference's centre and radius are continuous parameters (fitted by
#: :mod:`~tiwfs.optics.retrieval.kernel_fit`).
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
    inner = ndimage.distance_transform_edt(mask) * pixel > reach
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
