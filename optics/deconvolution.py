"""Rim-free retrieval: solve eq. 15 for the pupil field instead of neglecting the convolution.

The crossed lobe is the discrete correlation of the main pupil field ``U`` with the reference
aperture ``k`` (eq. 15): ``L[m] = sum_n U[m + n] k[n]`` where ``n`` runs over the pupil-grid
pixels of the reference (centred on ``B``) and ``m`` over the OTF lags.  The plain method
(eq. 16) replaces ``k`` by a Dirac, which blurs the phase by ``r`` near the rim and the segment
edges.  Here ``U`` is found by support-constrained least squares,

    minimise  || W (A U - L) ||^2 + tau ||U||^2,   U = 0 outside the known main pupil support,

with ``A`` the correlation (FFT products on a small padded grid), ``W`` the ``R + r`` cut and
``tau`` an optional Tikhonov weight; CGLS (conjugate gradients on the normal equations) solves
it, warm-started from the plain estimate.  Because the lobe has more samples than the support
has unknowns, the problem is over-determined and needs no regularisation without noise.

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
    """``Re <a, b>`` by plain ufuncs: BLAS nrm2/dot were seen 500x slower on these arrays."""
    return float((a.real * b.real + a.imag * b.imag).sum())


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
        Sub-pixel factor used to integrate the reference transmission over each pixel
        (1 = pixel-centre sampling, hard edges, as :func:`~optics.imaging.two_arm_pupil`
        samples it by default).  The kernel must match the reference as it was sampled: a
        one-pixel difference along its edge was measured to cost more than the plain
        method's error (docs/deconvolution.md).
    regularization : float
        Tikhonov weight ``tau``; the unit-sum kernel has gain 1 at zero frequency (0: none).
    tolerance : float
        Stopping rule: CGLS stops when the normal-equation residual
        ``||A^H W (L - A U) - tau U||`` falls below ``tolerance`` times ``||A^H W L||``.
    max_iterations : int
        Hard cap on CGLS iterations.
    """

    method = "deconvolve"
    #: Floor added to the kernel's power spectrum (1 at zero frequency) in the preconditioner,
    #: so that its zeros do not blow up the frequencies the support constraint must fix.
    preconditioner_floor = 1e-2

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
        max_iterations: int = 100,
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
        kernel /= kernel.sum()

        # Unknown field on the pupil-grid pixels q covering the support.
        qx = _index_range(-big_r / pixel, big_r / pixel)
        qy = _index_range(-big_r / pixel, big_r / pixel)
        self.x, self.y = qx * pixel, qy * pixel
        self.mask = self.support.inside(self.x[None, :], self.y[:, None])
        if not self.mask.any():
            raise ValueError("the main pupil support is empty on the deconvolution grid")

        # L[m] = sum_n U[m + n] k[n] is a convolution of U with the flipped kernel; on a padded
        # grid, lag m sits at index m + n_last - q_first (per axis), with no wrap-around.
        shape = tuple(sfft.next_fast_len(q.size + k.size - 1) for q, k in ((qy, ky), (qx, kx)))
        flipped = np.zeros(shape)
        flipped[: ky.size, : kx.size] = kernel[::-1, ::-1]
        self.kernel_spectrum = sfft.fft2(flipped, workers=workers)
        self.shape = shape
        self.unknown = np.zeros(shape, dtype=bool)
        self.unknown[: qy.size, : qx.size] = self.mask

        offset_y, offset_x = ky[-1] - qy[0], kx[-1] - qx[0]
        rows = self.lag_y + offset_y
        cols = self.lag_x + offset_x
        keep_rows = (rows >= 0) & (rows < shape[0])
        keep_cols = (cols >= 0) & (cols < shape[1])
        self.lag_rows, self.lag_cols = np.flatnonzero(keep_rows), np.flatnonzero(keep_cols)
        self.data_rows, self.data_cols = rows[keep_rows], cols[keep_cols]
        self.weight = np.zeros(shape, dtype=bool)
        self.weight[np.ix_(self.data_rows, self.data_cols)] = self.cut[
            np.ix_(self.lag_rows, self.lag_cols)
        ]
        # Warm start: the plain estimate, the lobe read at q = m + round(B / pixel).
        self.shift = (round(by / pixel), round(bx / pixel))
        self.regularization = regularization
        gain = np.abs(self.kernel_spectrum) ** 2
        self.inverse_gain = 1.0 / (gain + regularization + self.preconditioner_floor)

    def _forward(self, field: np.ndarray) -> np.ndarray:
        spectrum = sfft.fft2(field, workers=self.workers)
        spectrum *= self.kernel_spectrum
        return sfft.ifft2(spectrum, workers=self.workers, overwrite_x=True)

    def _adjoint(self, residual: np.ndarray) -> np.ndarray:
        spectrum = sfft.fft2(residual, workers=self.workers)
        spectrum *= self.kernel_spectrum.conj()
        return sfft.ifft2(spectrum, workers=self.workers, overwrite_x=True)

    def _data(self, lobe: np.ndarray) -> np.ndarray:
        data = np.zeros(self.shape, dtype=np.complex128)
        data[np.ix_(self.data_rows, self.data_cols)] = lobe[np.ix_(self.lag_rows, self.lag_cols)]
        return np.where(self.weight, data, 0)

    def _warm_start(self, lobe: np.ndarray) -> np.ndarray:
        start = np.zeros(self.shape, dtype=np.complex128)
        qy, qx = self.y / self.sampling.pupil_pixel, self.x / self.sampling.pupil_pixel
        ly = np.round(qy).astype(int) - self.shift[0] - self.lag_y[0]
        lx = np.round(qx).astype(int) - self.shift[1] - self.lag_x[0]
        inside_y = (ly >= 0) & (ly < lobe.shape[0])
        inside_x = (lx >= 0) & (lx < lobe.shape[1])
        block = np.zeros((qy.size, qx.size), dtype=np.complex128)
        block[np.ix_(inside_y, inside_x)] = lobe[np.ix_(ly[inside_y], lx[inside_x])]
        start[: qy.size, : qx.size] = block
        return np.where(self.unknown, start, 0)

    def _normal(self, field: np.ndarray) -> np.ndarray:
        """``P_S A^H W A P_S`` (+ ``tau``) applied to a field on the support."""
        image = np.where(self.weight, self._forward(field), 0)
        return np.where(self.unknown, self._adjoint(image), 0) + self.regularization * field

    def _precondition(self, residual: np.ndarray) -> np.ndarray:
        """Approximate inverse of the normal operator: the circulant ``1 / (|K|^2 + eps)``."""
        spectrum = sfft.fft2(residual, workers=self.workers)
        spectrum *= self.inverse_gain
        return np.where(self.unknown, sfft.ifft2(spectrum, workers=self.workers), 0)

    def solve(self, lobe: np.ndarray) -> tuple[np.ndarray, int]:
        """PCG solution of the normal equations of eq. 15: the pupil field, iterations used."""
        rhs = np.where(self.unknown, self._adjoint(self._data(lobe)), 0)
        scale = math.sqrt(_inner(rhs, rhs))
        field = self._warm_start(lobe)
        residual = rhs - self._normal(field)
        preconditioned = self._precondition(residual)
        direction = preconditioned.copy()
        rz = _inner(residual, preconditioned)
        iterations = 0
        limit = (self.tolerance * scale) ** 2
        while iterations < self.max_iterations and _inner(residual, residual) > limit:
            iterations += 1
            image = self._normal(direction)
            step = rz / _inner(direction, image)
            field += step * direction
            residual -= step * image
            preconditioned = self._precondition(residual)
            rz_next = _inner(residual, preconditioned)
            direction = preconditioned + (rz_next / rz) * direction
            rz = rz_next
        ny, nx = self.mask.shape
        return field[:ny, :nx], iterations

    def retrieve(self, frame: Frame | np.ndarray) -> Retrieval:
        """Retrieve one frame: lobe (as the plain method), deconvolution, phase, unwrapping."""
        field, self.last_iterations = self.solve(self.lobe(frame))
        return field_to_retrieval(
            field, self.mask, self.x, self.y, self.sampling.wavelength, self.method, self.unwrap
        )
