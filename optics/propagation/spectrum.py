"""The sampled spectrum of a simulated source: wavelengths and their relative weights.

The OPDs of the engine are achromatic (metres); each wavelength sample gets its own phase
``2 pi OPD / lambda`` and its own focal-plane scale ``x' = lambda F u`` (the bandwidth effect of
Henault 2005, section 4), and the frame is the weighted sum.  A top-hat band of full width
``Delta lambda`` is sampled at ``samples`` equally spaced wavelengths, both ends included.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from tiwfs.optics.pupil.sampling import require_positive


@dataclass(frozen=True)
class Spectrum:
    """Wavelength samples and relative weights.

    Parameters
    ----------
    wavelengths : sequence of float
        Sample wavelengths, metres (finite, > 0).
    weights : sequence of float, optional
        Relative weight of each sample (>= 0, positive sum); default uniform.  The forward
        model divides by their sum.
    bandwidth : float
        Full spectral width that the samples stand for, metres (recorded with the frames as
        ``BANDWID``; 0 for monochromatic light).
    """

    wavelengths: tuple[float, ...]
    weights: tuple[float, ...] | None = None
    bandwidth: float = 0.0

    def __post_init__(self) -> None:
        wavelengths = np.asarray(self.wavelengths, dtype=float)
        weights = (
            np.ones_like(wavelengths) if self.weights is None else np.asarray(self.weights, float)
        )
        if wavelengths.ndim != 1 or wavelengths.size == 0 or weights.shape != wavelengths.shape:
            raise ValueError(
                f"wavelengths and weights must be 1-D of equal length, got {wavelengths.shape} "
                f"and {weights.shape}"
            )
        if np.any(weights < 0) or not weights.sum() > 0:
            raise ValueError(f"weights must be >= 0 with a positive sum, got {weights.tolist()}")
        require_positive(min_wavelength=float(wavelengths.min()))
        if not (math.isfinite(self.bandwidth) and self.bandwidth >= 0):
            raise ValueError(f"bandwidth must be finite and >= 0, got {self.bandwidth!r}")
        # The samples keep their own float type: a numpy float64 wavelength (a band's samples)
        # makes the FocalPropagator scale its single-precision image in double precision, a
        # Python float in single precision, and every caller's frames are pinned to theirs.
        object.__setattr__(self, "wavelengths", tuple(self.wavelengths))
        object.__setattr__(self, "weights", tuple(float(w) for w in weights))

    @classmethod
    def monochromatic(cls, wavelength: float) -> Spectrum:
        """One wavelength (m), weight 1."""
        return cls((wavelength,))

    @classmethod
    def top_hat(cls, wavelength: float, bandwidth: float = 0.0, samples: int = 1) -> Spectrum:
        """A flat band of full width ``bandwidth`` centred on ``wavelength`` (m).

        Parameters
        ----------
        wavelength : float
            Centre wavelength, metres.
        bandwidth : float
            Full width, metres; 0 gives the centre wavelength alone (``samples`` ignored).
        samples : int
            Equally spaced wavelengths across the band, ends included (>= 2 for a band).

        Raises
        ------
        ValueError
            If ``bandwidth`` is negative or not finite, or a band has fewer than 2 samples.
        """
        if not (math.isfinite(bandwidth) and bandwidth >= 0):
            raise ValueError(f"bandwidth must be finite and >= 0, got {bandwidth!r}")
        if bandwidth == 0:
            return cls.monochromatic(wavelength)
        if not isinstance(samples, (int, np.integer)) or isinstance(samples, bool) or samples < 2:
            raise ValueError(
                f"spectral samples must be an integer >= 2 across a band, got {samples!r}"
            )
        return cls(tuple(wavelength + bandwidth * np.linspace(-0.5, 0.5, samples)), None, bandwidth)

    def __len__(self) -> int:
        return len(self.wavelengths)
