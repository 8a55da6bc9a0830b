"""A detector frame together with what the instrument knows about it."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from tiwfs.optics.pupil.apertures import Aperture
from tiwfs.optics.pupil.sampling import Geometry, Sampling, require_positive
from tiwfs.optics.pupil.support import PupilSupport


def check_finite_image(data: np.ndarray, name: str = "frame") -> None:
    """Raise ``ValueError`` if ``data`` is not a 2-D array of finite numbers."""
    if data.ndim != 2:
        raise ValueError(f"{name} must be a 2-D image, got shape {data.shape}")
    if data.size == 0:
        raise ValueError(f"{name} is empty (shape {data.shape})")
    bad = ~np.isfinite(data)
    if bad.any():
        iy, ix = np.argwhere(bad)[0]
        raise ValueError(
            f"{name} contains {int(bad.sum())} non-finite pixel(s) (NaN or inf), "
            f"first at [y={iy}, x={ix}]"
        )


#: Pixels equal to the maximum within the 3 x 3 around the brightest one that make a plateau:
#: more than the 4 equal pixels a symmetric peak centred on a pixel corner can have.
PLATEAU_PIXELS = 5


def clipped_pixels(data: np.ndarray) -> int:
    """Pixels of ``data`` equal to its maximum when they make a plateau at the brightest peak
    (a clipped, saturated frame), else 0.

    A PSF's peak is rounded, so its brightest pixels differ; full well or an ADC's top code
    flattens them to one value.  The plateau is counted when at least
    :data:`PLATEAU_PIXELS` of the 3 x 3 pixels around the brightest one share the maximum;
    the count returned is every pixel at that value (other clipped peaks included).
    """
    peak = data.max()
    at_peak = data == peak
    iy, ix = np.unravel_index(int(np.argmax(data)), data.shape)
    window = at_peak[max(iy - 1, 0) : iy + 2, max(ix - 1, 0) : ix + 2]
    return int(at_peak.sum()) if window.sum() >= PLATEAU_PIXELS else 0


@dataclass(frozen=True)
class Frame:
    """A focal-plane intensity image and its known geometry.

    Parameters
    ----------
    data : ndarray, shape (n, n)
        Detector intensities (any linear unit), indexed ``[y, x]``.
    wavelength, focal_length, pixel_pitch : float
        Centre wavelength, focal length and detector pitch, metres.
    geometry : Geometry
        Main and reference pupil sizes and the baseline.
    crpix : tuple of float
        1-based FITS pixel ``(CRPIX1, CRPIX2)`` = ``(x, y)`` of the optical axis; the default
        ``n/2 + 1`` is the FFT centre, 0-based index ``n // 2``.
    bandwidth : float
        Full spectral width in metres (0 for monochromatic light).
    extra : dict
        Further FITS cards (keyword -> value) that travel with the frame.
    support : PupilSupport
        The main pupil's obscuration, spiders and segments (default a clear disk).
    """

    data: np.ndarray
    wavelength: float
    focal_length: float
    pixel_pitch: float
    geometry: Geometry
    crpix: tuple[float, float] | None = None
    bandwidth: float = 0.0
    extra: dict = field(default_factory=dict)
    support: PupilSupport = PupilSupport()

    def __post_init__(self) -> None:
        data = np.asarray(self.data)
        check_finite_image(data)
        if data.shape[0] != data.shape[1]:
            raise ValueError(f"frame must be square, got shape {data.shape}")
        require_positive(
            wavelength=self.wavelength,
            focal_length=self.focal_length,
            pixel_pitch=self.pixel_pitch,
        )
        if not isinstance(self.support, PupilSupport):
            raise TypeError(f"support must be a PupilSupport, got {self.support!r}")
        if self.bandwidth < 0 or not np.isfinite(self.bandwidth):
            raise ValueError(f"bandwidth must be finite and >= 0, got {self.bandwidth!r}")
        object.__setattr__(self, "data", data)
        n = data.shape[0]
        if self.crpix is None:
            object.__setattr__(self, "crpix", (n / 2 + 1, n / 2 + 1))
        for name, value in zip(("CRPIX1", "CRPIX2"), self.crpix, strict=True):
            if not 0.5 <= value <= n + 0.5:
                raise ValueError(
                    f"{name} = {value} lies outside the {n}-pixel frame (allowed 0.5 to {n + 0.5})"
                )

    @property
    def sampling(self) -> Sampling:
        """The frame's focal sampling (raises if the frame size is odd)."""
        return Sampling(self.data.shape[0], self.wavelength, self.focal_length, self.pixel_pitch)

    @property
    def optical_axis(self) -> tuple[float, float]:
        """0-based ``(y, x)`` array position of the optical axis (may be fractional)."""
        return (self.crpix[1] - 1.0, self.crpix[0] - 1.0)

    @property
    def aperture(self) -> Aperture:
        """The main pupil the frame was made with: :attr:`support` inside ``R = PUPDIAM / 2``."""
        return self.support.aperture(self.geometry.pupil_radius)
