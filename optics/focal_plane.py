"""The focal plane of a single pupil: its field and image, for focal-plane phase retrieval.

One pupil map ``amplitude * exp(i phase)`` of ``n x n`` samples (a :class:`~tiwfs.optics.grid.
PupilGrid`, origin on index ``n // 2``) is zero-padded to ``N x N`` and Fourier transformed.
With ``N >= 2 n`` the image is sampled at or beyond Nyquist (``lambda F / D`` spans two focal
pixels or more), so the intensity, whose support is the pupil's autocorrelation, is not aliased.
The transform is unitary (``norm="ortho"``): the image sums to ``sum(amplitude^2)``, which is
how :mod:`tiwfs.optics.phase_retrieval` scales a measured frame of any photon count.

This module is what both sides share: :func:`focal_image` simulates (it is given the true
phase); :class:`FocalPlane` and :func:`defocus_phase` are known geometry that the retrievers
use too.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import scipy.fft

from tiwfs.optics.grid import PupilGrid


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

    def _start(self) -> int:
        # Pupil index n // 2 lands on focal-array index size // 2, then ifftshift puts it on 0.
        return self.size // 2 - self.n // 2

    def forward(self, pupil_field: np.ndarray) -> np.ndarray:
        """Focal field ``(size, size)``, zero frequency at index ``size // 2``."""
        padded = np.zeros((self.size, self.size), dtype=np.result_type(pupil_field, np.complex64))
        start = self._start()
        padded[start : start + self.n, start : start + self.n] = pupil_field
        focal = scipy.fft.fft2(scipy.fft.ifftshift(padded), norm="ortho", workers=-1)
        return scipy.fft.fftshift(focal)

    def backward(self, focal_field: np.ndarray) -> np.ndarray:
        """The adjoint of :meth:`forward` (its inverse, cropped to ``n x n``)."""
        padded = scipy.fft.fftshift(
            scipy.fft.ifft2(scipy.fft.ifftshift(focal_field), norm="ortho", workers=-1)
        )
        start = self._start()
        return padded[start : start + self.n, start : start + self.n]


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
