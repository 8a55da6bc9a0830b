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
Because the lobe has more samples than the support has unknowns, the problem is
over-determined and needs no regularisation without noise.

The unknown ``U`` lives on the pupil grid ``q = m + n``: integer multiples of the OTF pixel from
the main pupil centre, so the output map has exact coordinates even when ``B`` is not a whole
number of pixels.  The reference kernel must be sampled the way the frame's pupil was sampled
(``oversample``).
"""

from __future__ import annotations

import math

import numpy as np
import scipy.fft as sfft

from optics.apertures import Aperture, CircularPupil, transmission
from optics.frame import Frame
from optics.retrieval import Retrieval, Retriever, field_to_retrieval
from optics.sampling import Geometry, Sampling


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


class DeconvolvingRetriever(Retriever):
    """Support-constrained least-squares solution of eq. 15, reusable over many frames.

    Parameters
    ----------
    geometry, sampling, optical_axis, support, unwrap, allow_overlap, workers
        As for :class:`~optics.retrieval.Retriever`; ``support`` (default a disk of radius
        ``R``) is the known main pupil support that constrains the solution.
    reference : Aperture, optional
        Reference aperture in pupil coordinates (centred on the baseline vector); default a
        disk of radius ``r`` at ``B``.
    oversample : int
        Sub-pixel factor used to integrate the reference transmission (and to find the pixels
        the main support touches) over each pixel
        (1 = pixel-centre sampling, hard edges, as :func:`~optics.imaging.two_arm_pupil`
        samples it by default).  The kernel must match the reference as it was sampled: a
        one-pixel difference along its edge was measured to cost more than the plain
        method's error (docs/deconvolution.md).
    regularization : float
        Tikhonov weight ``tau``; the unit-sum kernel has gain 1 at zero frequency (0: none).
    tolerance : float
        Stopping rule: iterations stop when the normal-equation residual
        ``||P_S A^H (L - A U) - tau U||`` falls below ``tolerance`` times ``||P_S A^H L||``,
        or after ``max_iterations``.
    max_iterations : int
        Hard cap on the iterations.
    """

    method = "deconvolve"
    #: Grey edge pixels reach past R and r, so the lobe reaches past R + r: keep 2 more pixels.
    cut_margin = 2.0
    #: Floor added to the kernel's power spectrum (1 at zero frequency) in the preconditioner,
    #: so that its zeros do not blow up the frequencies the support constraint must fix.
    preconditioner_floor = 3e-2

    def __init__(
        self,
        geometry: Geometry,
        sampling: Sampling,
        optical_axis: tuple[float, float] | None = None,
        support: Aperture | None = None,
        unwrap: str = "auto",
        allow_overlap: bool = False,
        workers: int = -1,
        reference: Aperture | None = None,
        oversample: int = 1,
        regularization: float = 0.0,
        tolerance: float = 1e-6,
        max_iterations: int = 60,
    ) -> None:
        super().__init__(geometry, sampling, optical_axis, support, unwrap, allow_overlap, workers)
        if regularization < 0 or not np.isfinite(regularization):
            raise ValueError(f"regularization must be finite and >= 0, got {regularization!r}")
        if not 0 < tolerance < 1:
            raise ValueError(f"tolerance must lie in (0, 1), got {tolerance!r}")
        if max_iterations < 1:
            raise ValueError(f"max_iterations must be >= 1, got {max_iterations!r}")
        self.tolerance, self.max_iterations = tolerance, max_iterations
        pixel = sampling.pupil_pixel
        bx, by = geometry.baseline_vector
        r, big_r = geometry.reference_radius, geometry.pupil_radius

        # Reference kernel on the pupil-grid pixels n around B, normalised to unit sum so that
        # U keeps the scale of the lobe.
        kx = _index_range((bx - r) / pixel, (bx + r) / pixel)
        ky = _index_range((by - r) / pixel, (by + r) / pixel)
        aperture = reference or CircularPupil(r, center=(bx, by))
        kernel = transmission(aperture, kx[None, :] * pixel, ky[:, None] * pixel, pixel, oversample)
        if kernel.sum() <= 0:
            raise ValueError("the reference aperture covers no pupil pixel")
        kernel, ky, kx = _trim(kernel / kernel.sum(), ky, kx)

        # Unknown field on the pupil-grid pixels q covering the support.
        qx = _index_range(-big_r / pixel, big_r / pixel)
        qy = _index_range(-big_r / pixel, big_r / pixel)
        inside = self.support.inside(qx[None, :] * pixel, qy[:, None] * pixel)
        if not inside.any():
            raise ValueError("the main pupil support is empty on the deconvolution grid")
        # Unknowns: every pixel the support touches when sampled like the reference (grey edge
        # pixels whose centre lies just outside still carry light); the output map keeps the
        # pixel-centre mask.
        touched = transmission(
            self.support, qx[None, :] * pixel, qy[:, None] * pixel, pixel, oversample
        )
        touched, qy, qx = _trim(touched > 0, qy, qx)
        self.mask = self.support.inside(qx[None, :] * pixel, qy[:, None] * pixel)
        self.x, self.y = qx * pixel, qy * pixel

        # L[m] = sum_n U[m + n] k[n] is a convolution of U with the flipped kernel; on a padded
        # grid, lag m sits at index m + n_last - q_first (per axis), with no wrap-around.
        shape = tuple(sfft.next_fast_len(q.size + k.size - 1) for q, k in ((qy, ky), (qx, kx)))
        flipped = np.zeros(shape)
        flipped[: ky.size, : kx.size] = kernel[::-1, ::-1]
        spectrum = sfft.fft2(flipped, workers=workers)
        self.shape = shape
        self.unknown = np.zeros(shape, dtype=np.float32)
        self.unknown[: qy.size, : qx.size] = touched
        # The lobe is zero outside the R + r cut, and so is the true U * k there: the whole padded
        # grid is data, so A^H A is the circulant |K|^2 and costs one FFT pair.
        self.gain = (np.abs(spectrum) ** 2).astype(np.float32)
        self.matched = spectrum.conj().astype(np.complex64)
        self.inverse_gain = (1.0 / (self.gain + regularization + self.preconditioner_floor)).astype(
            np.float32
        )
        self.regularization = regularization
        offset = (ky[-1] - qy[0], kx[-1] - qx[0])
        self.data_slices = self._placement(offset, shape)
        # Warm start: the plain estimate, the lobe read at q = m + round(B / pixel).
        shift = (round(by / pixel) - qy[0], round(bx / pixel) - qx[0])
        self.start_slices = self._placement(shift, shape)

    def _placement(self, offset: tuple[int, int], shape: tuple[int, int]):
        """Slices placing the lobe (lag m) at grid index m + offset, clipped to the grid."""
        source, target = [], []
        for lags, shift, size in zip((self.lag_y, self.lag_x), offset, shape, strict=True):
            first, last = lags[0] + shift, lags[-1] + shift + 1
            low, high = max(first, 0), min(last, size)
            source.append(slice(low - first, high - first))
            target.append(slice(low, high))
        return tuple(source), tuple(target)

    def _place(self, lobe: np.ndarray, slices) -> np.ndarray:
        grid = np.zeros(self.shape, dtype=np.complex64)
        source, target = slices
        grid[target] = lobe[source]
        return grid

    def _filter(self, field: np.ndarray, response: np.ndarray) -> np.ndarray:
        """``P_S IFFT(response FFT(field))``: a circulant filter restricted to the support."""
        spectrum = sfft.fft2(field, workers=self.workers)
        spectrum *= response
        filtered = sfft.ifft2(spectrum, workers=self.workers, overwrite_x=True)
        filtered *= self.unknown
        return filtered

    def solve(self, lobe: np.ndarray) -> tuple[np.ndarray, int]:
        """PCG solution of the normal equations of eq. 15: the pupil field, iterations used.

        Single precision throughout: its rounding (~1e-7) is far below the lambda/1000 goal.
        """
        tau = self.regularization
        rhs = self._filter(self._place(lobe, self.data_slices), self.matched)
        limit = (self.tolerance**2) * _inner(rhs, rhs)
        field = self._place(lobe, self.start_slices)
        field *= self.unknown
        residual = rhs - self._filter(field, self.gain) - tau * field
        preconditioned = self._filter(residual, self.inverse_gain)
        direction = preconditioned.copy()
        rz = _inner(residual, preconditioned)
        iterations = 0
        while iterations < self.max_iterations and _inner(residual, residual) > limit:
            iterations += 1
            image = self._filter(direction, self.gain)
            if tau:
                image += tau * direction
            step = rz / _inner(direction, image)
            field += step * direction
            residual -= step * image
            preconditioned = self._filter(residual, self.inverse_gain)
            rz_next = _inner(residual, preconditioned)
            direction *= rz_next / rz
            direction += preconditioned
            rz = rz_next
        ny, nx = self.mask.shape
        return field[:ny, :nx], iterations

    def retrieve(self, frame: Frame | np.ndarray) -> Retrieval:
        """Retrieve one frame: lobe (as the plain method), deconvolution, phase, unwrapping."""
        field, self.last_iterations = self.solve(self.lobe(frame))
        return field_to_retrieval(
            field, self.mask, self.x, self.y, self.sampling.wavelength, self.method, self.unwrap
        )
