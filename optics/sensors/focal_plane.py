"""The focal plane of a single pupil: its field and image, for focal-plane phase retrieval.

One pupil map ``amplitude * exp(i phase)`` of ``n x n`` samples (a :class:`~tiwfs.optics.pupil.grid.
PupilGrid`, origin on index ``n // 2``) is zero-padded to ``N x N`` and Fourier transformed.
With ``N >= 2 n`` the image is sampled at or beyond Nyquist (``lambda F / D`` spans two focal
pixels or more), so the intensity, whose support is the pupil's autocorrelation, is not aliased.
The transform is unitary (``norm="ortho"``): the image sums to ``sum(amplitude^2)``, which is
how :mod:`tiwfs.optics.sensors.phase_retrieval` scales a measured frame of any photon count.

This module is what both sides share: :func:`focal_image` simulates (it is given the true
phase); :class:`FocalPlane` and :func:`defocus_phase` are known geometry that the retrievers
use too.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import scipy.fft

from tiwfs.optics.pupil.grid import PupilGrid


@dataclass(frozen=True)
class FocalPlane:
    """Unitary propagation between an ``n x n`` pupil and an ``N x N`` focal plane.

    Parameters
    ----------
    n : int
        Pupil samples per side (the pupil grid), >= 2.
    size : int
        Focal samples per side, ``>= n``; :meth:`nyquist` picks the smallest fast size
        ``>= 2 n``.  Both are centred: pupil index ``n // 2`` and focal index ``size // 2``
        are the origins.
    """

    n: int
    size: int

    def __post_init__(self) -> None:
        for name in ("n", "size"):
            value = getattr(self, name)
            if not isinstance(value, (int, np.integer)) or isinstance(value, bool) or value < 2:
                raise ValueError(f"{name} must be an integer >= 2, got {value!r}")
        if self.size < self.n:
            raise ValueError(f"focal size must be >= the pupil size {self.n}, got {self.size}")

    @classmethod
    def nyquist(cls, n: int, oversampling: float = 2.0) -> FocalPlane:
        """The plane of the smallest fast FFT size ``>= oversampling * n`` (``>= 2``: Nyquist).

        Raises
        ------
        ValueError
            If ``oversampling`` is below 2 (the image would alias) or not finite.
        """
        if not (math.isfinite(oversampling) and oversampling >= 2):
            raise ValueError(f"oversampling must be >= 2 (Nyquist), got {oversampling!r}")
        return cls(n, scipy.fft.next_fast_len(math.ceil(oversampling * n)))

    @property
    def pixels(self) -> int:
        """Focal samples (detector pixels) of one frame."""
        return self.size * self.size

    def _blocks(self) -> list[tuple[slice, slice]]:
        """``(pupil, focal array)`` index ranges, per axis, of the pupil in FFT order.

        Pupil index ``n // 2`` goes to array index 0 and the rows before it wrap to the end:
        what ``ifftshift`` of the centred zero-padded pupil gives, without its ``N x N`` copy.
        """
        half = self.n // 2
        return [
            (slice(half, self.n), slice(0, self.n - half)),
            (slice(0, half), slice(self.size - half, self.size)),
        ]

    def forward_fft_order(self, pupil_field: np.ndarray) -> np.ndarray:
        """Focal field ``(size, size)`` in FFT order (zero frequency at index 0).

        What the iterative retrievers use: they put their measured moduli in FFT order once
        (:meth:`to_fft_order`) rather than shift two arrays per iteration.
        """
        padded = np.zeros((self.size, self.size), dtype=np.result_type(pupil_field, np.complex64))
        for rows, focal_rows in self._blocks():
            for cols, focal_cols in self._blocks():
                padded[focal_rows, focal_cols] = pupil_field[rows, cols]
        return scipy.fft.fft2(padded, norm="ortho", workers=-1, overwrite_x=True)

    def backward_fft_order(self, focal_field: np.ndarray) -> np.ndarray:
        """The adjoint of :meth:`forward_fft_order` (its inverse, cropped to ``n x n``)."""
        padded = scipy.fft.ifft2(focal_field, norm="ortho", workers=-1)
        pupil = np.empty((self.n, self.n), dtype=padded.dtype)
        for rows, focal_rows in self._blocks():
            for cols, focal_cols in self._blocks():
                pupil[rows, cols] = padded[focal_rows, focal_cols]
        return pupil

    @staticmethod
    def to_fft_order(focal: np.ndarray) -> np.ndarray:
        """A centred focal array (zero frequency at ``size // 2``) in FFT order."""
        return scipy.fft.ifftshift(focal)

    def forward(self, pupil_field: np.ndarray) -> np.ndarray:
        """Focal field ``(size, size)``, zero frequency at index ``size // 2``."""
        return scipy.fft.fftshift(self.forward_fft_order(pupil_field))

    def backward(self, focal_field: np.ndarray) -> np.ndarray:
        """The adjoint of :meth:`forward` (its inverse, cropped to ``n x n``)."""
        return self.backward_fft_order(self.to_fft_order(focal_field))


def defocus_phase(grid: PupilGrid, radius: float, ptv_waves: float) -> np.ndarray:
    """A known defocus ``2 pi ptv_waves (r / radius)^2`` radians on ``grid`` (PTV over ``radius``).

    The diversity phase of a frame taken out of focus: moving the detector by ``dz`` adds
    ``dz / (8 N^2)`` of OPD PTV over the pupil (``N`` the focal ratio), i.e. this map with
    ``ptv_waves = dz / (8 N^2 lambda)``.
    """
    if not (math.isfinite(radius) and radius > 0):
        raise ValueError(f"radius must be a finite number > 0, got {radius!r}")
    if not math.isfinite(ptv_waves):
        raise ValueError(f"defocus must be finite, got {ptv_waves!r} waves")
    x, y = grid.coordinates()
    return 2 * math.pi * ptv_waves * (x**2 + y**2) / radius**2


def focal_image(
    plane: FocalPlane, amplitude: np.ndarray, phase: np.ndarray, diversity: np.ndarray | None = None
) -> np.ndarray:
    """The noiseless image ``|forward(amplitude exp(i (phase + diversity)))|^2`` (simulation).

    Parameters
    ----------
    plane : FocalPlane
        The propagation.
    amplitude, phase : ndarray, shape (n, n)
        Pupil transmission and the wavefront (radians).
    diversity : ndarray, shape (n, n), optional
        A known phase added to the wavefront (a defocused frame), radians.

    Returns
    -------
    ndarray, shape (size, size)
        Intensity, summing to ``sum(amplitude^2)``.
    """
    total = phase if diversity is None else phase + diversity
    return np.abs(plane.forward(amplitude * np.exp(1j * total))) ** 2
