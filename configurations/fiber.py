"""Single-mode fibre: coupling of a telescope's focal field into its mode, and its optical path.

Coupling efficiency is the overlap of the telescope's focal field with the fibre mode,
computed in the telescope's pupil where the mode's back-propagated field is the Gaussian
``G = exp(-rho^2 / w_p^2)`` of radius ``w_p = lambda f / (pi w_0)`` (``w_0`` the mode
radius, half the mode-field diameter, ``f`` the focal length):

    eta = |sum A exp(i phi) G|^2 / (sum |A|^2 * pi w_p^2 / 2)

(``sum`` over pupil pixels of area ``delta^2``, which cancels).  For a clear circular pupil of
radius ``a`` this is ``2 (1 - exp(-beta^2))^2 / beta^2`` with ``beta = a / w_p``, at most
0.8145 at ``beta = 1.1209`` (Shaklan & Roddier 1988).  Obscuration, aberrations (the
fibre turns them into a loss of amplitude, not of wavefront quality) and a lateral offset of
the fibre lower it.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field

import numpy as np
from scipy.optimize import minimize_scalar

from tiwfs.configurations.checks import require_fraction, require_positive
from tiwfs.optics.pupil import zernike
from tiwfs.optics.pupil.apertures import CircularPupil, transmission
from tiwfs.optics.pupil.grid import PupilGrid

SPEED_OF_LIGHT = 299_792_458.0


def clear_pupil_coupling(beta: float) -> float:
    """Analytic coupling of a clear circular pupil, ``2 (1 - exp(-beta^2))^2 / beta^2``."""
    return 2 * (1 - math.exp(-(beta**2))) ** 2 / beta**2


def best_clear_pupil_coupling() -> tuple[float, float]:
    """``(beta, eta)`` maximising :func:`clear_pupil_coupling` (about 1.1209, 0.8145)."""
    result = minimize_scalar(
        lambda b: -clear_pupil_coupling(b),
        bounds=(0.5, 2.0),
        method="bounded",
        options={"xatol": 1e-10},
    )
    return float(result.x), float(-result.fun)


@dataclass(frozen=True)
class SingleModeFiber:
    """A single-mode fibre.

    Parameters
    ----------
    mode_field_diameter : float
        ``2 w_0``, metres.
    length : float
        Metres.
    group_index : float
        Group index of the guided mode.
    dispersion : float
        Chromatic dispersion ``D = (1 / L) d tau / d lambda`` in s/m^2
        (1 ps/(nm km) = 1e-6 s/m^2).
    attenuation : float
        dB per metre.
    """

    mode_field_diameter: float = 4.3e-6
    length: float = 10.0
    group_index: float = 1.4632
    dispersion: float = -300e-6
    attenuation: float = 0.012

    def __post_init__(self) -> None:
        require_positive(
            "fibre",
            mode_field_diameter=self.mode_field_diameter,
            length=self.length,
            group_index=self.group_index,
        )
        if self.attenuation < 0:
            raise ValueError(f"fibre attenuation must be >= 0 dB/m, got {self.attenuation}")

    @property
    def mode_radius(self) -> float:
        """``w_0``, metres."""
        return self.mode_field_diameter / 2

    @property
    def transmission(self) -> float:
        """Power transmission over the fibre's length."""
        return 10 ** (-self.attenuation * self.length / 10)

    def optical_path(self, wavelength: float, reference_wavelength: float) -> float:
        """Group optical path at ``wavelength``: ``c tau``, with ``tau`` linear in wavelength.

        ``c L (n_g / c + D (lambda - lambda_0))``: what a broadband fringe envelope sees.
        """
        delay = self.length * (
            self.group_index / SPEED_OF_LIGHT
            + self.dispersion * (wavelength - reference_wavelength)
        )
        return SPEED_OF_LIGHT * delay


@dataclass(frozen=True)
class AuxiliaryTelescope:
    """The Michelson layout's auxiliary telescope, feeding the fibre at its focus.

    Parameters
    ----------
    diameter : float
        Metres.
    focal_length : float
        Metres (the fibre sits at this focus).
    obscuration : float
        Central obscuration radius over the pupil radius.
    wfe : mapping of int to float
        Its WFE or adaptive-optics residual as Noll Zernike coefficients, metres RMS.
    reflections : int
        Mirrors before the fibre.
    """

    diameter: float = 0.2
    focal_length: float = 1.2
    obscuration: float = 0.0
    wfe: Mapping[int, float] = field(default_factory=dict)
    reflections: int = 2

    def __post_init__(self) -> None:
        require_positive(
            "auxiliary telescope", "m", diameter=self.diameter, focal_length=self.focal_length
        )
        require_fraction("obscuration", self.obscuration, "[0, 1)")

    @property
    def area(self) -> float:
        """Collecting area, square metres."""
        return math.pi * (self.diameter / 2) ** 2 * (1 - self.obscuration**2)

    def coupling(
        self,
        fiber: SingleModeFiber,
        wavelength: float,
        offset: tuple[float, float] = (0.0, 0.0),
        wfe: Mapping[int, float] | None = None,
        n: int = 128,
    ) -> float:
        """Coupling efficiency into ``fiber`` (module docstring).

        ``offset`` is the fibre's lateral offset from the focus, metres; ``wfe`` adds to the
        telescope's own WFE.
        """
        radius = self.diameter / 2
        pixel = 2 * radius / (n - 4)
        x, y = PupilGrid(n, pixel).coordinates()
        # Exact area fraction of each pixel: both integrals below weigh a pixel by its
        # clear area (the field is uniform over it), so a grey edge is not squared.
        area = transmission(CircularPupil(radius, self.obscuration * radius), x, y, pixel, "exact")
        terms = {**self.wfe}
        for j, c in (wfe or {}).items():
            terms[j] = terms.get(j, 0.0) + c
        opd = zernike.synthesize(terms, x, y, radius) if terms else 0.0
        # A fibre displaced by d in the focal plane sees the field tilted by d / f.
        tilt = (x * offset[0] + y * offset[1]) / self.focal_length
        phase = 2 * np.pi * (opd + tilt) / wavelength
        w_pupil = wavelength * self.focal_length / (math.pi * fiber.mode_radius)
        mode = np.exp(-(x**2 + y**2) / w_pupil**2)
        overlap = np.sum(area * np.exp(1j * phase) * mode) * pixel**2
        power = np.sum(area) * pixel**2
        return float(abs(overlap) ** 2 / (power * math.pi * w_pupil**2 / 2))

    def best_focal_length(self, fiber: SingleModeFiber, wavelength: float) -> float:
        """Focal length matching the mode to a clear pupil (``beta`` of the best coupling)."""
        beta, _ = best_clear_pupil_coupling()
        return (self.diameter / 2) / beta * math.pi * fiber.mode_radius / wavelength
