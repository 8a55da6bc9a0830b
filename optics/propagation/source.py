"""Photon budget of a star: magnitude in a broad photometric band to photons per second.

The band is modelled as a rectangle of width ``Delta lambda`` centred on its effective
wavelength, over which the zero-magnitude spectral flux density ``f_lambda`` of the Vega system
is taken as flat.  The photon rate collected by an area ``S`` with throughput ``T`` is then::

    N = 10 ** (-0.4 m) * f_lambda * Delta lambda * S * T / (h c / lambda_eff)

This is the usual back-of-the-envelope budget: good to ~10-20 % against synthetic photometry
through the real passbands (whose widths differ between compilations by that much), which is
enough for a noise budget.  Henault 2005 (section 4) asks for a narrow spectral filter of a few
per cent; ``bandwidth_fraction`` gives the photons through such a filter centred on the band.

The source's angular extent is :class:`UniformDisk`: an incoherent sum of point sources, each
of which tilts the whole entrance pupil (both arms) by its direction.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from types import MappingProxyType

import numpy as np
from scipy.constants import c as SPEED_OF_LIGHT
from scipy.constants import h as PLANCK

from tiwfs.optics.pupil.sampling import Geometry, require_positive

# 1 erg cm^-2 s^-1 Angstrom^-1 = 1e-7 J / (1e-4 m^2 * 1 s * 1e-10 m) = 1e7 W m^-2 m^-1.
_CGS_FLAMBDA_TO_SI = 1.0e7


@dataclass(frozen=True)
class Band:
    """A broad photometric band in the Vega system.

    Parameters
    ----------
    name : str
        Band letter (``"V"``, ``"K"`` ...).
    wavelength : float
        Effective wavelength, metres.
    width : float
        Band width ``Delta lambda``, metres (the rectangle that carries the band's flux).
    flux_density : float
        Spectral flux density ``f_lambda`` of a zero-magnitude star, W m^-2 m^-1.
    """

    name: str
    wavelength: float
    width: float
    flux_density: float

    @property
    def fractional_width(self) -> float:
        """``Delta lambda / lambda_eff`` of the whole band."""
        return self.width / self.wavelength


def _band(name: str, wavelength_um: float, width_um: float, flambda_cgs: float) -> Band:
    return Band(name, wavelength_um * 1e-6, width_um * 1e-6, flambda_cgs * _CGS_FLAMBDA_TO_SI)


# Johnson-Cousins-Glass bands, Vega = 0.  Effective wavelengths and zero-magnitude f_lambda
# (erg cm^-2 s^-1 A^-1) from Bessell, Castelli & Plez 1998, A&A 333, 231, Table A2; the
# widths are the Delta lambda tabulated alongside those zero points (as compiled e.g. in
# P. Martini's "Useful astronomical data" page).  Other compilations (Bessell 2005, ARA&A 43,
# 293; Binney & Merrifield 1998) quote FWHMs that differ by up to ~20 % (J, K), which is the
# accuracy of this rectangle model.  With these numbers a V = 0 star gives 996 photons
# s^-1 cm^-2 A^-1, the textbook ~1000.
BANDS: MappingProxyType[str, Band] = MappingProxyType(
    {
        b.name: b
        for b in (
            _band("U", 0.366, 0.060, 417.5e-11),
            _band("B", 0.438, 0.090, 632.0e-11),
            _band("V", 0.545, 0.085, 363.1e-11),
            _band("R", 0.641, 0.150, 217.7e-11),
            _band("I", 0.798, 0.150, 112.6e-11),
            _band("J", 1.220, 0.260, 31.47e-11),
            _band("H", 1.630, 0.290, 11.38e-11),
            _band("K", 2.190, 0.410, 3.961e-11),
        )
    }
)


def get_band(name: str | Band) -> Band:
    """Look up a band by letter (case-insensitive); a :class:`Band` is returned unchanged.

    Raises
    ------
    ValueError
        If the letter is not one of :data:`BANDS`.
    """
    if isinstance(name, Band):
        return name
    key = str(name).strip().upper()
    if key not in BANDS:
        raise ValueError(f"band must be one of {', '.join(BANDS)}, got {name!r}")
    return BANDS[key]


def photon_energy(wavelength: float) -> float:
    """Energy ``h c / lambda`` of one photon, joules."""
    require_positive(wavelength=wavelength)
    return PLANCK * SPEED_OF_LIGHT / wavelength


def _check_throughput(throughput: float) -> None:
    if not (math.isfinite(throughput) and 0.0 < throughput <= 1.0):
        raise ValueError(f"throughput must lie in (0, 1], got {throughput!r}")


def photon_rate(
    magnitude: float,
    band: str | Band,
    collecting_area: float,
    throughput: float = 1.0,
    bandwidth_fraction: float | None = None,
) -> float:
    """Photons per second collected from a star of ``magnitude`` in ``band``.

    Parameters
    ----------
    magnitude : float
        Apparent magnitude in the band (Vega system).
    band : str or Band
        Band letter (U, B, V, R, I, J, H, K) or a :class:`Band`.
    collecting_area : float
        Collecting area, m^2 (e.g. ``pi r^2`` for the reference pupil).
    throughput : float
        Optical transmission in ``(0, 1]`` (detector QE belongs to the detector model).
    bandwidth_fraction : float, optional
        ``Delta lambda / lambda`` of a narrower filter centred on the band; at most the band's
        own fractional width.  ``None`` takes the whole band.

    Returns
    -------
    float
        Photons per second.
    """
    b = get_band(band)
    if not math.isfinite(magnitude):
        raise ValueError(f"magnitude must be finite, got {magnitude!r}")
    require_positive(collecting_area=collecting_area)
    _check_throughput(throughput)
    width = b.width
    if bandwidth_fraction is not None:
        limit = b.fractional_width
        if not (math.isfinite(bandwidth_fraction) and 0.0 < bandwidth_fraction <= limit):
            # Beyond the band the flat zero-point flux has no meaning: ask for another band.
            raise ValueError(
                f"bandwidth_fraction must lie in (0, {limit:.4g}] (the {b.name} band's own "
                f"Delta lambda / lambda), got {bandwidth_fraction!r}"
            )
        width = bandwidth_fraction * b.wavelength
    power = 10.0 ** (-0.4 * magnitude) * b.flux_density * width * collecting_area * throughput
    return power / photon_energy(b.wavelength)


def photons_per_frame(
    magnitude: float,
    band: str | Band,
    collecting_area: float,
    exposure: float,
    throughput: float = 1.0,
    bandwidth_fraction: float | None = None,
) -> float:
    """Expected photons collected during one exposure of ``exposure`` seconds.

    Same parameters as :func:`photon_rate`; the result is ``photon_rate(...) * exposure``, the
    ``photons`` argument of :meth:`tiwfs.optics.propagation.detector.Detector.expose`.
    """
    require_positive(exposure=exposure)
    return photon_rate(magnitude, band, collecting_area, throughput, bandwidth_fraction) * exposure


def collecting_area(geometry: Geometry, amplitude_ratio: float = 1.0) -> float:
    """Area (m^2) that brings light to the detector: ``pi (R^2 + C_A^2 r^2)``.

    Both arms collect; a reference of amplitude ratio ``C_A`` transmits ``C_A^2`` of the light
    that falls on its disk.
    """
    require_positive(amplitude_ratio=amplitude_ratio)
    return math.pi * (geometry.pupil_radius**2 + amplitude_ratio**2 * geometry.reference_radius**2)


@dataclass(frozen=True)
class UniformDisk:
    """A uniform-disk source of angular diameter ``diameter`` (radians; 0 is a point).

    Parameters
    ----------
    diameter : float
        Angular diameter, radians (finite, >= 0).
    rings : int
        Rings of point sources around the central one (hexapolar sampling, >= 0).
    """

    diameter: float = 0.0
    rings: int = 3

    def __post_init__(self) -> None:
        if not (math.isfinite(self.diameter) and self.diameter >= 0):
            raise ValueError(f"diameter must be finite and >= 0 rad, got {self.diameter!r}")
        rings = self.rings
        if not isinstance(rings, (int, np.integer)) or isinstance(rings, bool) or rings < 0:
            raise ValueError(f"rings must be an integer >= 0, got {rings!r}")

    def points(self) -> tuple[np.ndarray, np.ndarray]:
        """Equal-area sample directions ``(m, 2)`` (radians, ``(x, y)``) and weights summing to 1.

        Ring ``k`` carries ``6k`` equal points at radius ``k / (rings + 1/2)`` of the disk's,
        so that each point stands for an equal share of the disk area (the centre one for the
        inner disk).
        """
        if self.diameter == 0:
            return np.zeros((1, 2)), np.ones(1)
        points, weights = [(0.0, 0.0)], [1.0]
        for k in range(1, self.rings + 1):
            count = 6 * k
            radius = self.diameter / 2 * k / (self.rings + 0.5)
            angles = 2 * np.pi * (np.arange(count) + 0.5 * (k % 2)) / count
            points += [(radius * math.cos(a), radius * math.sin(a)) for a in angles]
            weights += [1.0] * count
        return np.array(points), np.array(weights) / np.sum(weights)
