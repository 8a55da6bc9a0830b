"""The intermediate layout (paper, Figure 11): a telephoto lens of the telescope's focal length.

The reference beam, collimated, crosses a trombone delay line, is folded by a periscope of
two flats (one at ``(B, 0)`` sending it towards the axis, one turning it by ``90 deg - theta``)
and focused by the telephoto lens onto the main image point ``P``, arriving at
``sin(theta) = B / F`` from the axis: the angle at which a pupil at ``B`` would send it.  The
star stays on the lens axis, so the lens works on axis.  Mirrors: 4 (delay line) + 2
(periscope) against the main arm's 2; the lens transmits ``lens_transmission`` per surface.

The telephoto is a positive plano-convex group and a negative plano-concave group; their
separation is solved (paraxially) so that the lens has exactly the telescope's focal length.
Its chromatic focal shift and OPD against wavelength come from tracing it at each wavelength.
The lens may instead be given as a prescription (:class:`LensPrescription`, surface tables as
``tiwfs trace`` reads them): an optimised achromat (``tiwfs optimize``, docs/optimization.md).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from typing import ClassVar

from scipy.optimize import brentq

from tiwfs.configurations.degrees_of_freedom import INTERMEDIATE, DegreesOfFreedom
from tiwfs.configurations.elements import DelayLine, amplitude_ratio, fold_mirror
from tiwfs.configurations.fizeau import main_arm
from tiwfs.configurations.layout import Layout, TwoArms
from tiwfs.optics.raytrace.materials import glass
from tiwfs.optics.raytrace.paraxial import first_order
from tiwfs.optics.raytrace.placement import Placement
from tiwfs.optics.raytrace.surfaces import CircularAperture, Shape
from tiwfs.optics.raytrace.system import CoordinateBreak, Element, OpticalSystem, Surface, break_to


@dataclass(frozen=True)
class Telephoto:
    """Two-group telephoto lens: a positive plano-convex and a negative plano-concave singlet.

    Parameters
    ----------
    front_focal_length, rear_focal_length : float
        Thin-lens focal lengths of the groups, metres (positive, negative).
    front_glass, rear_glass : str
        Catalogue glasses.
    front_thickness, rear_thickness : float
        Centre thicknesses, metres.
    """

    front_focal_length: float = 1.5
    rear_focal_length: float = -0.5
    front_glass: str = "N-BK7"
    rear_glass: str = "N-BK7"
    front_thickness: float = 0.008
    rear_thickness: float = 0.005

    def __post_init__(self) -> None:
        if not (self.front_focal_length > 0 > self.rear_focal_length):
            raise ValueError(
                "a telephoto needs front_focal_length > 0 > rear_focal_length, got "
                f"{self.front_focal_length} and {self.rear_focal_length}"
            )
        for name in ("front_glass", "rear_glass"):
            glass(getattr(self, name))

    def surfaces(self, separation: float, semi_diameter: float, design_wavelength: float):
        """The four lens surfaces (stop on the first); the last thickness is set by the caller."""
        front, rear = glass(self.front_glass), glass(self.rear_glass)
        n1 = float(front.index(design_wavelength))
        n2 = float(rear.index(design_wavelength))
        clear = CircularAperture(semi_diameter)
        return [
            Surface(
                Shape.from_radius((n1 - 1) * self.front_focal_length),
                self.front_thickness,
                front,
                aperture=clear,
                stop=True,
                name="L1 front",
            ),
            Surface(Shape(), separation, aperture=clear, name="L1 back"),
            Surface(
                Shape.from_radius((n2 - 1) * self.rear_focal_length),
                self.rear_thickness,
                rear,
                aperture=clear,
                name="L2 front",
            ),
            Surface(Shape(), 0.0, aperture=clear, name="L2 back"),
        ]

    def solve(self, focal_length: float, semi_diameter: float, wavelength: float) -> list:
        """Surfaces with the separation that gives ``focal_length`` and the image at focus."""
        f1, f2 = self.front_focal_length, self.rear_focal_length
        if not (focal_length > f1 and f1 + f2 > 0):
            raise ValueError(
                f"a telephoto of focal length {focal_length} m needs front_focal_length "
                f"{f1} m below it and above |rear_focal_length| {-f2} m"
            )

        def efl_error(separation: float) -> float:
            lens = self.surfaces(separation, semi_diameter, wavelength)
            return first_order(_lens_system(lens, semi_diameter, wavelength)).efl - focal_length

        # The focal length falls from +inf at separation f1 + f2 to about f1 at f1.
        try:
            separation = brentq(efl_error, (f1 + f2) * 1.0001, f1 * 0.9999, xtol=1e-13)
        except ValueError:  # thick lenses: the thin-lens bracket holds no solution
            raise ValueError(
                f"no lens separation gives a telephoto of focal length {focal_length:g} m with "
                f"front_focal_length {f1:g} m and rear_focal_length {f2:g} m (the thick "
                "lenses move the range reached): change the focal lengths or thicknesses"
            ) from None
        lens = self.surfaces(separation, semi_diameter, wavelength)
        return _focused(lens, semi_diameter, wavelength)


@dataclass(frozen=True)
class LensPrescription:
    """A reference lens given surface by surface (the first is the stop).

    Parameters
    ----------
    surfaces : tuple of Surface
        The lens surfaces in order; the last one's thickness is the distance to the image
        (the detector at the main image point).  Surfaces without a clear aperture get the
        layout's (``1.05 r``).
    focus_solve : bool
        The last thickness is solved to the paraxial focus at the design wavelength
        (``thickness = "paraxial focus"`` in the design file).

    Notes
    -----
    The lens is used as given: its focal length is not solved to the telescope's (the
    ``efl`` an optimisation constrains), and the degrees of freedom ``lens_decenter_*``
    move its first two surfaces, ``lens_despace`` the second surface's thickness (the first
    group of a two-singlet lens, and the gap after it).
    """

    surfaces: tuple[Surface, ...]
    focus_solve: bool = False

    def __post_init__(self) -> None:
        if len(self.surfaces) < 2:
            raise ValueError(
                f"a reference lens needs at least 2 surfaces, got {len(self.surfaces)}"
            )
        if any(s.mirror for s in self.surfaces):
            raise ValueError("a reference lens has no mirror surfaces")

    def solve(self, focal_length: float, semi_diameter: float, wavelength: float) -> list:
        """The surfaces (stop on the first, clear apertures filled in), focused if asked."""
        clear = CircularAperture(semi_diameter)
        lens = [
            replace(s, aperture=s.aperture or clear, stop=index == 0)
            for index, s in enumerate(self.surfaces)
        ]
        return _focused(lens, semi_diameter, wavelength) if self.focus_solve else lens


def _lens_system(lens: list[Surface], semi_diameter: float, wavelength: float) -> OpticalSystem:
    """The lens alone, onto a plain image surface, with an entrance pupil of radius
    ``semi_diameter``, at ``wavelength``."""
    return OpticalSystem((*lens, Surface()), 2 * semi_diameter, (wavelength,))


def _focused(lens: list[Surface], semi_diameter: float, wavelength: float) -> list[Surface]:
    """``lens`` with its last thickness set to the paraxial image distance at ``wavelength``."""
    data = first_order(_lens_system(lens, semi_diameter, wavelength))
    return [*lens[:-1], replace(lens[-1], thickness=data.image_distance)]


def periscope_arm(
    lens: list[Surface],
    baseline: float,
    focal_length: float,
    image_frame: Placement,
    delay: list[Element],
    lead: float = 0.2,
    fold_errors: tuple[tuple[float, float], tuple[float, float]] = ((0, 0), (0, 0)),
    detector: Placement | None = None,
) -> list[Element]:
    """Delay line, periscope folds and a lens focusing on the origin of ``image_frame``.

    ``lens`` ends with its image distance as the last thickness; ``lead`` is the distance
    from the second fold to the lens; ``detector`` (default ``image_frame``) is where the
    image surface actually sits (a refocused detector: the arm stays built for
    ``image_frame``).  Raises if the baseline is too short for the folds.
    """
    theta = math.asin(baseline / focal_length)
    length = sum(float(s.thickness) for s in lens)
    reach = lead + length  # from the second fold to P, along the arriving beam
    x_fold2 = reach * math.sin(theta)
    across = abs(baseline - x_fold2)
    beam = 2 * max(float(s.aperture.semi_diameter) for s in lens if s.aperture is not None)
    if not across > beam:
        raise ValueError(
            f"the periscope folds would sit {across:.4g} m apart, within the beam diameter "
            f"{beam:.4g} m: change the lens lead ({lead} m) or the baseline"
        )
    # The first fold sends the beam towards the axis when the second fold lies inside the
    # baseline, outwards otherwise; the second turns it to arrive at theta from the axis.
    inward = x_fold2 < baseline
    quarter = math.radians(45.0)
    first_tilt = quarter if inward else -quarter
    second_tilt = (-quarter if inward else quarter) - theta / 2
    z_p = float(image_frame.origin[2])
    z_folds = z_p - reach * math.cos(theta)
    z_delay = z_folds - 0.3
    elements: list[Element] = [CoordinateBreak(thickness=z_delay, name="to delay line")]
    elements += delay
    # The last element (the delay line's, or the leading break) reaches the first fold.
    elements[-1] = replace(
        elements[-1],
        thickness=z_folds - z_delay - _delay_length(delay) + (0.0 if delay else z_delay),
    )
    elements += fold_mirror((0.0, first_tilt), -across, fold_errors[0], "P1", (baseline, 0, 0))
    elements += fold_mirror((0.0, second_tilt), lead, fold_errors[1], "P2")
    elements += lens
    elements.append(break_to(elements, detector or image_frame, "to image plane"))
    elements.append(Surface(name="image"))
    return elements


def lens_reference_arm(
    layout: Layout, lens: list[Surface], focal_length: float, delay: list[Element]
) -> OpticalSystem:
    """A layout's reference arm: ``delay``, periscope and ``lens`` onto the main focus.

    The arm is built for the nominal focus (``back_focus`` behind M1); the detector sits
    where the layout's ``focus`` degree of freedom moved it, as in the main arm (light
    along ``+z`` there).  The first periscope fold carries the ``periscope_tilt_*`` errors.
    """
    back_focus = layout.telescope.back_focus
    elements = periscope_arm(
        lens,
        layout.baseline,
        focal_length,
        Placement((0.0, 0.0, back_focus)),
        delay,
        layout.periscope_lead,
        fold_errors=((layout.dof("periscope_tilt_x"), layout.dof("periscope_tilt_y")), (0, 0)),
        detector=Placement((0.0, 0.0, back_focus + layout.dof("focus"))),
    )
    return OpticalSystem(tuple(elements), 2 * layout.reference_radius, (layout.wavelength,))


def _delay_length(delay: list[Element]) -> float:
    """Axial advance of a delay line's elements (its gap), the last thickness excluded."""
    return sum(
        float(e.thickness) for e in delay[:-1] if isinstance(e, CoordinateBreak) and e.thickness > 0
    )


@dataclass(frozen=True)
class IntermediateLayout(Layout):
    """The intermediate layout; parameters as :class:`~tiwfs.configurations.fizeau.FizeauLayout`
    plus the ``telephoto`` (or a :class:`LensPrescription`), its per-surface
    ``lens_transmission`` and ``periscope_lead`` (the distance from the second periscope fold
    to the lens, metres), and
    ``design_wavelength`` (the lens is solved there; default ``wavelength``: see
    :meth:`~tiwfs.configurations.layout.Layout.at_wavelength`)."""

    lens_transmission: float = 0.995
    telephoto: Telephoto | LensPrescription = field(default_factory=Telephoto)
    delay_line: DelayLine = field(default_factory=DelayLine)
    delay_setting: float = 0.0
    periscope_lead: float = 0.2
    design_wavelength: float | None = None

    KIND: ClassVar[str] = "intermediate"
    DEGREES_OF_FREEDOM: ClassVar[DegreesOfFreedom] = INTERMEDIATE
    POINTING: ClassVar[tuple[str, str]] = ("fold_tilt_x", "fold_tilt_y")

    def _build(self) -> TwoArms:
        scope = self.telescope
        main = main_arm(scope, self, self.wavelength)
        focal = first_order(main).efl
        design = self.design_wavelength or self.wavelength
        lens = self.telephoto.solve(focal, self.reference_radius * 1.05, design)
        shift = (self.dof("lens_decenter_x"), self.dof("lens_decenter_y"), 0.0)
        lens[0], lens[1] = (replace(s, decenter=shift) for s in lens[:2])
        lens[1] = replace(lens[1], thickness=lens[1].thickness + self.dof("lens_despace"))
        delay = self.delay_line.surfaces(
            self.delay_setting + self.dof("delay_error"),
            (self.dof("fold_tilt_x"), self.dof("fold_tilt_y")),
        )
        reference = lens_reference_arm(self, lens, focal, delay)
        ratio = amplitude_ratio(2, 6, self.reflectivity, self.lens_transmission**4)
        return self._two_arms(main, reference, ratio, 6)
