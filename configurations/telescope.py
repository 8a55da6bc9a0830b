"""Cassegrain-family telescopes (classical Cassegrain or Ritchey-Chretien) as ray-traced arms.

Two-mirror equations (object at infinity, all distances positive): primary focal length
``f1``, secondary magnification ``m = F / f1``, primary-to-secondary separation ``d`` and back
focus ``delta`` (focus behind the primary vertex).  The secondary sees a virtual object
``p = f1 - d`` beyond it and images it at ``b = m p = d + delta``, so ``d = (F - delta) /
(m + 1)`` and its radius is ``R2 = 2 p b / (b - p)``.  Conics: ``K1 = -1``,
``K2 = -((m + 1) / (m - 1))^2`` for the classical Cassegrain; for the Ritchey-Chretien
(Schroeder, Astronomical Optics, eq. 6.2.8, with ``beta = delta / f1``)

    K1 = -1 - 2 (1 + beta) / (m^2 (m - beta)),
    K2 = -((m + 1) / (m - 1))^2 - 2 m (m + 1) / ((m - beta) (m - 1)^3).

In the ray model (:mod:`tiwfs.optics.raytrace`) light travels ``+z`` to M1 at the origin, back to
M2 at ``z = -d``, and forward to the focus at ``z = delta``; radii are negative (both centres
of curvature lie towards ``-z``), as in a lens-design code.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

from tiwfs.configurations.checks import require_positive
from tiwfs.configurations.degrees_of_freedom import DegreesOfFreedom, segment_pistons
from tiwfs.optics.pupil.apertures import Aperture
from tiwfs.optics.pupil.support import PupilSupport
from tiwfs.optics.raytrace.surfaces import CircularAperture, Shape
from tiwfs.optics.raytrace.system import Surface

Kind = Literal["ritchey-chretien", "cassegrain"]


#: The largest secondary magnification ``m = F / f1`` a design may ask for.
MAX_MAGNIFICATION = 1000.0


def two_mirror_conics(kind: Kind, magnification: float, beta: float) -> tuple[float, float]:
    """``(K1, K2)`` of a classical Cassegrain or a Ritchey-Chretien (module docstring)."""
    m = magnification
    k2_cassegrain = -(((m + 1) / (m - 1)) ** 2)
    if kind == "cassegrain":
        return -1.0, k2_cassegrain
    if kind != "ritchey-chretien":
        raise ValueError(f"kind must be 'ritchey-chretien' or 'cassegrain', got {kind!r}")
    k1 = -1 - 2 * (1 + beta) / (m**2 * (m - beta))
    k2 = k2_cassegrain - 2 * m * (m + 1) / ((m - beta) * (m - 1) ** 3)
    return k1, k2


@dataclass(frozen=True)
class Telescope:
    """A two-mirror telescope: prescription plus the pupil support the Fourier engine needs.

    Parameters
    ----------
    diameter : float
        Entrance pupil (M1 clear) diameter, metres.
    m1_radius, m2_radius : float
        Vertex radii, metres, signed as in the module docstring (both negative).
    m1_conic, m2_conic : float
        Conic constants.
    separation : float
        M1 to M2 distance, metres (> 0).
    back_focus : float
        Focus position behind the M1 vertex, metres (the image plane sits there).
    support : PupilSupport
        The main pupil inside ``R``: central obscuration, spider vanes, hexagonal segments of
        M1 (default a clear, monolithic disk).  The same object a frame records.
    """

    diameter: float
    m1_radius: float
    m1_conic: float
    m2_radius: float
    m2_conic: float
    separation: float
    back_focus: float
    support: PupilSupport = PupilSupport()

    def __post_init__(self) -> None:
        require_positive("telescope", "m", diameter=self.diameter, separation=self.separation)
        if not isinstance(self.support, PupilSupport):
            raise TypeError(f"support must be a PupilSupport, got {self.support!r}")
        if self.m1_radius >= 0 or self.m2_radius >= 0:
            raise ValueError(
                f"m1_radius and m2_radius must be < 0 (concave M1, convex M2 with light "
                f"along +z), got {self.m1_radius} and {self.m2_radius}"
            )

    @classmethod
    def design(
        cls,
        diameter: float,
        focal_length: float,
        primary_focal_length: float,
        back_focus: float,
        kind: Kind = "ritchey-chretien",
        support: PupilSupport | None = None,
    ) -> Telescope:
        """Solve the two-mirror equations for a focal length, primary and back focus;
        ``support`` as for the constructor (default a clear disk)."""
        f1, big_f, delta = primary_focal_length, focal_length, back_focus
        if not (f1 > 0 and big_f > f1):
            raise ValueError(f"need focal_length > primary_focal_length > 0, got {big_f} and {f1}")
        m = big_f / f1
        # Real secondaries magnify 2 to 30 times; far beyond, the conics overflow (a primary
        # focal length of 1e-300 m is a slip, not a telescope).
        if not m <= MAX_MAGNIFICATION:
            raise ValueError(
                f"focal_length / primary_focal_length = {m:.4g} (the secondary's magnification) "
                f"must be <= {MAX_MAGNIFICATION:g}: got {big_f} m and {f1} m"
            )
        d = (big_f - delta) / (m + 1)
        p, b = f1 - d, d + delta
        if not (0 < d < f1):
            raise ValueError(f"back_focus {delta} m puts M2 at {d:.4g} m, outside (0, f1 = {f1} m)")
        k1, k2 = two_mirror_conics(kind, m, delta / f1)
        return cls(
            diameter, -2 * f1, k1, -2 * p * b / (b - p), k2, d, delta, support or PupilSupport()
        )

    @property
    def radius(self) -> float:
        """Pupil radius ``R``, metres."""
        return self.diameter / 2

    @property
    def primary_focal_length(self) -> float:
        """``f1 = |R1| / 2``, metres."""
        return -self.m1_radius / 2

    @property
    def segment_count(self) -> int:
        """Segments of M1: ``1 + 3 n (n + 1)`` for ``n`` hexagonal rings, 0 if monolithic."""
        rings = self.support.segment_rings
        return 1 + 3 * rings * (rings + 1) if rings else 0

    @property
    def segment_degrees_of_freedom(self) -> DegreesOfFreedom:
        """One piston per M1 segment, ``segment_piston_k`` (:func:`segment_pistons`, ``k`` as
        in :class:`~tiwfs.optics.pupil.apertures.HexSegmentedPupil`); none if monolithic."""
        return segment_pistons(self.segment_count)

    def pupil_support(self) -> Aperture:
        """The main pupil (obscuration, spiders, segments) for the Fourier engine: the
        :attr:`support` inside ``R``, built as ``tiwfs retrieve`` rebuilds it from a frame's
        cards (:meth:`~tiwfs.optics.pupil.support.PupilSupport.aperture`)."""
        return self.support.aperture(self.radius)

    def mirrors(
        self,
        m1: dict | None = None,
        m2: dict | None = None,
        m1_aperture: CircularAperture | None = None,
        m2_aperture: CircularAperture | None = None,
        despace: float = 0.0,
        radius_errors: tuple[float, float] = (0.0, 0.0),
        conic_errors: tuple[float, float] = (0.0, 0.0),
    ) -> list[Surface]:
        """M1 (the stop) and M2 as surfaces; the caller appends what follows M2.

        ``m1`` / ``m2`` hold ``decenter`` and ``tilt`` tuples; ``despace`` lengthens the
        M1-M2 gap (M2 moves towards ``-z``) while the image plane stays put.
        """
        m1, m2 = m1 or {}, m2 or {}
        primary = Surface(
            Shape.from_radius(self.m1_radius + radius_errors[0], self.m1_conic + conic_errors[0]),
            -(self.separation + despace),
            mirror=True,
            stop=True,
            aperture=m1_aperture,
            name="M1",
            **m1,
        )
        secondary = Surface(
            Shape.from_radius(self.m2_radius + radius_errors[1], self.m2_conic + conic_errors[1]),
            self.separation + despace + self.back_focus,
            mirror=True,
            aperture=m2_aperture,
            name="M2",
            **m2,
        )
        return [primary, secondary]
