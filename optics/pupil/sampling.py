"""Pupil/focal sampling and the two-aperture geometry, with the checks that keep them valid.

The detector samples the focal plane with pitch ``p`` on an ``n x n`` array; the discrete
inverse Fourier transform of that frame is the OTF sampled in pupil coordinates with pixel
``lambda F / (n p)`` (eq. 11 of Henault 2005).  A simulation that wants its FFT to land on the
detector pixels uses that same value as its pupil pixel.
"""

from __future__ import annotations

import math
import warnings
from dataclasses import dataclass

import numpy as np

from tiwfs.optics.pupil.grid import PupilGrid


def require_positive(**values: float) -> None:
    """Raise ``ValueError`` naming the first value that is not a finite positive number."""
    for name, value in values.items():
        if not (np.isfinite(value) and value > 0):
            raise ValueError(f"{name} must be a finite positive number, got {value!r}")


@dataclass(frozen=True)
class Sampling:
    """Focal-plane sampling of an ``n x n`` detector frame.

    Parameters
    ----------
    n : int
        Array size (pixels per side).  Must be even so that the optical axis sits on the
        FFT centre ``n // 2`` exactly.
    wavelength : float
        Centre wavelength in metres.
    focal_length : float
        Effective focal length in metres.
    pixel_pitch : float
        Detector pixel pitch in metres.
    """

    n: int
    wavelength: float
    focal_length: float
    pixel_pitch: float

    def __post_init__(self) -> None:
        if not isinstance(self.n, (int, np.integer)) or self.n < 2 or self.n % 2:
            raise ValueError(f"n must be an even integer >= 2, got {self.n!r}")
        require_positive(
            wavelength=self.wavelength,
            focal_length=self.focal_length,
            pixel_pitch=self.pixel_pitch,
        )

    @classmethod
    def from_pupil_pixel(
        cls, n: int, wavelength: float, focal_length: float, pupil_pixel: float
    ) -> Sampling:
        """Sampling whose OTF pixel (in pupil coordinates) is ``pupil_pixel`` metres."""
        require_positive(pupil_pixel=pupil_pixel, wavelength=wavelength, focal_length=focal_length)
        return cls(n, wavelength, focal_length, wavelength * focal_length / (n * pupil_pixel))

    @property
    def pupil_pixel(self) -> float:
        """OTF sample spacing expressed in pupil coordinates, ``lambda F / (n p)`` in metres."""
        return self.wavelength * self.focal_length / (self.n * self.pixel_pitch)

    def pupil_coordinates(self) -> np.ndarray:
        """1-D pupil coordinates (m) of the array indices, the origin on index ``n // 2``."""
        return PupilGrid(self.n, self.pupil_pixel).axis()


@dataclass(frozen=True)
class Geometry:
    """What the instrument knows of its pupil plane (eq. 1).

    Parameters
    ----------
    pupil_radius : float
        Main (telescope) pupil radius ``R`` in metres.
    reference_radius : float
        Reference pupil radius ``r`` in metres; must be smaller than ``R``.
    baseline : float
        Centre-to-centre distance ``B`` in metres.
    baseline_angle : float
        Direction of the reference pupil seen from the main one, radians from +x towards +y.
    """

    pupil_radius: float
    reference_radius: float
    baseline: float
    baseline_angle: float = 0.0

    def __post_init__(self) -> None:
        require_positive(
            pupil_radius=self.pupil_radius,
            reference_radius=self.reference_radius,
            baseline=self.baseline,
        )
        if not np.isfinite(self.baseline_angle):
            raise ValueError(f"baseline_angle must be finite, got {self.baseline_angle!r}")
        if self.reference_radius >= self.pupil_radius:
            raise ValueError(
                f"reference_radius r = {self.reference_radius:g} m must be smaller than "
                f"pupil_radius R = {self.pupil_radius:g} m"
            )

    @property
    def baseline_vector(self) -> tuple[float, float]:
        """Reference pupil centre ``(x, y)`` in metres."""
        return (
            self.baseline * math.cos(self.baseline_angle),
            self.baseline * math.sin(self.baseline_angle),
        )

    @property
    def lobe_radius(self) -> float:
        """Radius ``R + r`` of the crossed OTF lobe (eq. 15)."""
        return self.pupil_radius + self.reference_radius

    @property
    def minimum_baseline(self) -> float:
        """Smallest baseline that keeps the crossed lobe off the central OTF, ``3R + r``."""
        return 3 * self.pupil_radius + self.reference_radius

    def validate(self, pupil_pixel: float, n: int, allow_overlap: bool = False) -> None:
        """Check lobe separation (eq. 14) and that the OTF support fits the array.

        Parameters
        ----------
        pupil_pixel : float
            OTF sample spacing in pupil coordinates (m).
        n : int
            Array size.
        allow_overlap : bool
            Accept ``B <= 3R + r`` with a warning instead of an error (the lobes then overlap
            the central OTF term and the plain retrieval is biased).

        Raises
        ------
        ValueError
            If the lobes overlap (unless allowed) or the OTF support does not fit the array
            (see :meth:`check_aliasing`).
        """
        self.check_separation(allow_overlap)
        self.check_aliasing(pupil_pixel, n)

    def check_separation(self, allow_overlap: bool = False) -> None:
        """Raise (or warn, with ``allow_overlap``) unless ``B > 3R + r`` (eq. 14)."""
        if self.baseline <= self.minimum_baseline:
            message = (
                f"baseline B = {self.baseline:g} m <= 3R + r = {self.minimum_baseline:g} m "
                f"(R = {self.pupil_radius:g} m, r = {self.reference_radius:g} m): the crossed "
                "OTF lobe overlaps the central term"
            )
            if not allow_overlap:
                raise ValueError(
                    message
                    + "; accept it with --allow-overlap (tiwfs) or allow_overlap=True (Python)"
                )
            warnings.warn(message, stacklevel=3)

    def check_aliasing(self, pupil_pixel: float, n: int) -> None:
        """Raise unless the lobe's reach ``max(|Bx|, |By|) + R + r`` along each axis lies inside
        the array half-width ``(n/2 - 1) * pupil_pixel`` (no wrap-around of the lobes)."""
        require_positive(pupil_pixel=pupil_pixel)
        bx, by = self.baseline_vector
        reach = max(abs(bx), abs(by)) + self.lobe_radius
        limit = (n // 2 - 1) * pupil_pixel
        if reach > limit:
            raise ValueError(
                f"OTF support max(|Bx|, |By|) + R + r = {reach:g} m exceeds the array "
                f"half-width (n/2 - 1) * pixel = {limit:g} m (n = {n}, pupil pixel = "
                f"{pupil_pixel:g} m): the crossed lobe would alias"
            )
