"""Circulant filters ``IFFT(H FFT(x))`` applied many times on one small fixed grid.

The deconvolution's conjugate gradients apply two such filters per iteration on a grid of about
``2(R + r)`` pixels (~150^2), some tens of times per frame, so the transform speed sets the
frame rate.  FFTW plans (through pyFFTW), made once per grid on preallocated aligned buffers,
run these filters about 2x faster than ``scipy.fft`` (pocketfft) in single precision (about
170-290 us against 420-560 us per 128^2-144^2 complex64 filter on the 2-core reference
machine, timed by hand); a whole deconvolution, which also does other work, gains 1.05-1.6x
(benchmarks/bench_deconvolution.py).
``scipy.fft`` remains the fallback where pyFFTW is not installed, with the same results to
single-precision rounding.

The statistics of a frame's noise in its DFT live here too (:func:`noise_correlation`,
:func:`pair_counts`, :func:`effective_samples`): the fringe check and the leak test both
count the independent samples of a set of lags, and this module imports nothing else of
the retrieval.
"""

from __future__ import annotations

import threading

import numpy as np
import scipy.fft as sfft

from tiwfs.optics.pupil.fftw import pyfftw

BACKENDS = ("auto", "fftw", "fftw-measure", "scipy")


#: Odd parts ``m`` of the transform sizes ``2^a m`` used: FFTW's estimated plans (and
#: pocketfft) run these at 12-16 ns per pixel for a filter on 96^2-192^2 grids, against 18-28
#: for odd parts with 3^3, 3^4, 5^3 or 7 (108^2, 162^2, 125^2, 135^2, 105^2), measured on the
#: 2-core reference machine.
FAST_ODD_PARTS = (1, 3, 5, 9, 15)


def fast_length(n: int) -> int:
    """The smallest ``2^a m >= n`` with ``m`` in :data:`FAST_ODD_PARTS`."""
    if n < 1:
        raise ValueError(f"transform length must be >= 1, got {n}")
    best = None
    for odd in FAST_ODD_PARTS:
        size = odd
        while size < n:
            size *= 2
        best = size if best is None else min(best, size)
    return best


class CirculantFilter:
    """Applies ``P IFFT(H FFT(x))`` on one complex64 grid, ``P`` a fixed elementwise mask.

    Parameters
    ----------
    shape : tuple of int
        Grid shape.
    mask : ndarray
        Elementwise factor applied to every filtered output (e.g. a support projection), of
        ``shape``.
    threads : int
        Threads per transform (FFTW only; scipy's ``workers`` start threads per call, which
        was measured to make transforms of this size 3x slower).
    backend : {"auto", "fftw", "fftw-measure", "scipy"}
        ``"fftw"``: estimated FFTW plans, made at once and the same in every process, so
        results repeat bit for bit (unless this process made measured plans of the same
        size, whose wisdom FFTW then reuses).  ``"fftw-measure"``: plans FFTW times on this machine
        (0.1-0.2 s per grid, once per process): up to 29 % faster for a whole deconvolution on
        some grids, slower on others (benchmarks/bench_deconvolution.py), and the chosen
        algorithm, hence the rounding (~1e-7), may differ between processes.
        ``"auto"`` is ``"fftw"`` where pyFFTW is installed, else ``"scipy"``.
    """

    def __init__(
        self, shape: tuple[int, int], mask: np.ndarray, threads: int = 1, backend: str = "auto"
    ) -> None:
        if backend not in BACKENDS:
            raise ValueError(f"backend must be one of {BACKENDS}, got {backend!r}")
        if backend.startswith("fftw") and pyfftw is None:
            raise ValueError(f"backend {backend!r} needs pyFFTW, which is not installed")
        if threads < 1:
            raise ValueError(f"threads must be >= 1, got {threads}")
        self.shape = tuple(shape)
        if mask.shape != self.shape:
            raise ValueError(f"mask shape {mask.shape} differs from the grid's {self.shape}")
        self.mask = mask.astype(np.complex64)
        self.threads = threads
        self.backend = "scipy" if backend == "scipy" or pyfftw is None else "fftw"
        self.planner = "FFTW_MEASURE" if backend == "fftw-measure" else "FFTW_ESTIMATE"
        self._local = threading.local()
        if self.backend == "fftw":
            self._plans()  # plan now, not inside the first timed frame

    def __getstate__(self) -> dict:
        # Plans and buffers are per process and per thread: rebuilt where the filter lands.
        state = self.__dict__.copy()
        del state["_local"]
        return state

    def __setstate__(self, state: dict) -> None:
        self.__dict__.update(state)
        self._local = threading.local()

    def _plans(self):
        """This thread's buffers and plans ``(space, spectrum, forward, backward)``: each
        thread gets its own, so that one filter serves a thread pool."""
        plans = getattr(self._local, "plans", None)
        if plans is None:
            space = pyfftw.empty_aligned(self.shape, dtype=np.complex64)
            spectrum = pyfftw.empty_aligned(self.shape, dtype=np.complex64)
            # Estimated plans by default: the same algorithm in every process, hence the same
            # rounding and iterations (measured plans moved case 3's stop from 69 to 65).
            options = dict(axes=(0, 1), flags=(self.planner,), threads=self.threads)
            forward = pyfftw.FFTW(space, spectrum, **options)
            backward = pyfftw.FFTW(spectrum, space, direction="FFTW_BACKWARD", **options)
            plans = self._local.plans = (space, spectrum, forward, backward)
        return plans

    def response(self, transfer: np.ndarray) -> np.ndarray:
        """The transfer function ``H`` in the form :meth:`apply` takes (complex64, with the
        inverse transform's ``1/N`` folded in where the backend leaves it out)."""
        if transfer.shape != self.shape:
            raise ValueError(
                f"transfer shape {transfer.shape} differs from the grid's {self.shape}"
            )
        if self.backend == "fftw":
            transfer = transfer / transfer.size
        return np.asarray(transfer, dtype=np.complex64)

    def apply(self, field: np.ndarray, response: np.ndarray, project: bool = True) -> np.ndarray:
        """``mask * IFFT(response * FFT(field))``, a new array; ``response`` from
        :meth:`response`.  ``project=False`` leaves the mask out: the same plans then serve
        the unprojected filter (the deconvolution's prediction of the lobe)."""
        if self.backend == "scipy":
            spectrum = sfft.fft2(field, workers=1)
            spectrum *= response
            filtered = sfft.ifft2(spectrum, workers=1, overwrite_x=True)
            if project:
                filtered *= self.mask
            return filtered
        space, spectrum, forward, backward = self._plans()
        np.copyto(space, field)
        forward.execute()
        spectrum *= response
        backward.execute()
        return np.multiply(space, self.mask) if project else space.copy()


def noise_correlation(variance: np.ndarray, width: int) -> np.ndarray:
    """``|rho(m)|^2 = |V(m)|^2 / |V(0)|^2``, ``V`` the DFT of a frame's noise-variance map, at
    the lag differences a set of ``width`` spectrum columns holds.

    A frame's noise is independent from pixel to pixel with a variance map ``v`` (photon
    noise: the expected counts, which the frame itself estimates); the noise of its DFT at
    lags ``f`` and ``g`` then has covariance ``V(f - g)``.  A PSF concentrated in a few pixels
    makes neighbouring lags' noise nearly equal.  White noise (the read noise) only adds to
    ``V(0)``: photon noise alone is the most correlated the frame's noise can be.

    Parameters
    ----------
    variance : ndarray
        The ``(n, n)`` real noise-variance map (counts, through the frame's taper squared).
    width : int
        Columns of the spectrum the sets lie on (at most ``n // 2``).

    Returns
    -------
    ndarray, shape ``(n, 2 width)``
        ``|rho|^2`` at every row difference (FFT order) and at the column differences
        ``0 .. width - 1`` then ``-width .. -1``, the layout :func:`pair_counts` gives.  Only
        those columns are transformed (a real FFT along x, then ``width + 1`` column FFTs);
        the negative ones follow from ``|V(dy, -s)| = |V(-dy, s)|`` (``v`` is real).
    """
    n = variance.shape[0]
    reach = min(width + 1, variance.shape[1] // 2 + 1)
    rows = sfft.rfft(np.asarray(variance, dtype=np.float64), axis=1, workers=1)[:, :reach]
    power = np.abs(sfft.fft(rows, axis=0, workers=1)) ** 2
    power /= max(float(power[0, 0]), np.finfo(float).tiny)
    correlation = np.zeros((n, 2 * width))
    kept = min(width, reach)
    correlation[:, :kept] = power[:, :kept]
    shifts = np.arange(1, reach)
    correlation[:, 2 * width - shifts] = power[(-np.arange(n)) % n][:, shifts]
    return correlation


def pair_counts(samples: np.ndarray) -> np.ndarray:
    """How many pairs of a set of spectrum samples lie at each lag difference.

    Parameters
    ----------
    samples : ndarray, shape ``(n, width)``
        1 on the set's samples (rows periodic over ``n``, columns not), 0 elsewhere.

    Returns
    -------
    ndarray, shape ``(n, 2 width)``
        The set's autocorrelation (one FFT pair) in :func:`noise_correlation`'s layout; its
        ``[0, 0]`` is the number of samples.
    """
    n, width = samples.shape
    padded = np.zeros((n, 2 * width))
    padded[:, :width] = samples
    return np.round(sfft.irfft2(np.abs(sfft.rfft2(padded)) ** 2, s=padded.shape))


def effective_samples(pairs: np.ndarray, correlation: np.ndarray) -> float:
    """The number of independent samples that the mean power of a set of DFT samples is
    worth: ``N^2 / sum_{i, j} |rho(f_i - f_j)|^2`` (``N`` for independent samples, 1 for
    identical ones).

    The variance of the mean of ``|Z_i|^2`` over circular Gaussian samples of equal power
    ``P`` and correlations ``rho_ij`` is ``P^2 / N^2 sum_{i, j} |rho_ij|^2``.

    Parameters
    ----------
    pairs : ndarray
        The set's :func:`pair_counts`.
    correlation : ndarray
        :func:`noise_correlation` of the frame, on the same columns.

    Returns
    -------
    float
        ``N_eff``, between 1 and ``N``.
    """
    count = float(pairs[0, 0])
    return count**2 / max(float(np.sum(pairs * correlation)), count)
