"""The Fizeau layout (paper, Figure 10): the reference arm uses off-axis extensions of M1 and M2.

The reference arm is a sub-aperture of radius ``r`` of the parent M1 and M2 surfaces, centred
``B`` away along ``+x``; the collimated beam first crosses a trombone delay line
(:class:`~tiwfs.configurations.elements.DelayLine`).  Main arm: M1, M2 (2 reflections); reference:
the delay line's 4 mirrors, M1', M2' (6), hence ``C_A = reflectivity^2`` in amplitude.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import ClassVar

import numpy as np

from tiwfs.configurations.compensators import STEPS, null_by_newton
from tiwfs.configurations.degrees_of_freedom import FIZEAU, DegreesOfFreedom
from tiwfs.configurations.elements import DelayLine, amplitude_ratio
from tiwfs.configurations.layout import Layout, TwoArms, cached_property
from tiwfs.configurations.telescope import Telescope
from tiwfs.optics.raytrace.launch import launch
from tiwfs.optics.raytrace.surfaces import CircularAperture
from tiwfs.optics.raytrace.system import OpticalSystem, Surface


def main_arm(telescope: Telescope, layout: Layout, wavelength: float) -> OpticalSystem:
    """The telescope with the main degrees of freedom of ``layout`` applied."""
    mirrors = telescope.mirrors(
        m2={
            "decenter": (layout.dof("m2_decenter_x"), layout.dof("m2_decenter_y"), 0.0),
            "tilt": (layout.dof("m2_tilt_x"), layout.dof("m2_tilt_y"), 0.0),
        },
        despace=layout.dof("m2_despace"),
        radius_errors=(layout.dof("m1_radius_error"), layout.dof("m2_radius_error")),
        conic_errors=(layout.dof("m1_conic_error"), layout.dof("m2_conic_error")),
    )
    mirrors[-1] = _refocused(mirrors[-1], layout.dof("focus"))
    return OpticalSystem((*mirrors, Surface(name="image")), telescope.diameter, (wavelength,))


def _refocused(surface: Surface, focus: float) -> Surface:
    """The last mirror with the image plane (the detector) ``focus`` further along the light."""
    from dataclasses import replace

    return replace(surface, thickness=surface.thickness + focus)


@dataclass(frozen=True)
class FizeauLayout(Layout):
    """Fizeau layout of a Cassegrain-family telescope.

    Parameters
    ----------
    perturbation, balance, allow_overlap, telescope, baseline, reference_radius, wavelength,
    reflectivity
        As for :class:`~tiwfs.configurations.layout.Layout`.
    delay_line : DelayLine
    delay_setting : float
        Optical delay commanded to the line, metres.
    pointing : tuple of float, optional
        ``(x, y)`` tilt of the first delay-line mirror that puts the nominal reference image
        on the main one; ``None`` (default) solves it (:attr:`reference_pointing`).
    m2_section : CircularAperture, optional
        The M2' section; ``None`` (default) cuts it around the nominal reference beam
        (:attr:`reference_section`).
    monolithic : bool
        ``True`` (default, the paper's off-axis extensions): M1' and M2' are parts of the M1
        and M2 substrates, so every main-mirror error (M2 decenter, tilt and despace, the
        radius and conic errors) moves or deforms them too, and ``ref_m2_*`` adds the
        section's own error on top (tilts add to first order).  ``False``: separate mirrors
        that only ``ref_m2_*`` moves.
    """

    delay_line: DelayLine = field(default_factory=DelayLine)
    delay_setting: float = 0.0
    pointing: tuple[float, float] | None = None
    m2_section: CircularAperture | None = None
    monolithic: bool = True

    KIND: ClassVar[str] = "fizeau"
    DEGREES_OF_FREEDOM: ClassVar[DegreesOfFreedom] = FIZEAU
    POINTING: ClassVar[tuple[str, str]] = ("fold_tilt_x", "fold_tilt_y")

    def _nominal(self) -> dict:
        return {
            **super()._nominal(),
            "pointing": self.reference_pointing,
            "m2_section": self.reference_section,
        }

    @cached_property
    def reference_section(self) -> CircularAperture:
        """The M2' off-axis section, cut around the nominal reference beam.

        Solved once on the nominal design (a mirror is cut once) and kept by every perturbed
        layout derived from it, so that a misaligned beam can walk off it.
        """
        if self.m2_section is not None:
            return self.m2_section
        mirrors = self.telescope.mirrors()
        system = OpticalSystem((*mirrors, Surface()), 2 * self.reference_radius)
        return section_on(system, 1, (self.baseline, 0.0), self.reference_radius)

    @cached_property
    def reference_pointing(self) -> tuple[float, float]:
        """Tilt of the first delay-line mirror that lands the nominal reference image on ``P``.

        The parent surfaces, used 2 to 4 pupil radii off axis, send the reference beam a
        little off the main focus (their higher-order aberration); an aligned instrument
        points the delay line's first mirror to correct it.  Newton's method on the chief
        ray's landing point, with a finite-difference Jacobian.
        """
        if self.pointing is not None:
            return self.pointing

        def miss(tilt: np.ndarray) -> np.ndarray:
            pointing = (float(tilt[0]), float(tilt[1]))
            return self._nominal_copy(balance=0.0, pointing=pointing).arms.reference_miss()

        tilt = null_by_newton(miss, np.zeros(2), STEPS["pointing"], iterations=3)
        return float(tilt[0]), float(tilt[1])

    def _build(self) -> TwoArms:
        scope = self.telescope
        main = main_arm(scope, self, self.wavelength)
        # Reference sections: M1' is a disk around (B, 0); M2' is centred where the
        # reference chief ray meets the parent M2, sized from the marginal rays with a margin.
        b = self.baseline
        # 5 % oversize: the pointing tilt walks the beam a little across the section.
        m1_section = CircularAperture(self.reference_radius * 1.05, 0.0, (b, 0.0))
        # A section cut from its parent's substrate follows the parent's errors; its own
        # ref_m2_* error comes on top.
        parent = 1.0 if self.monolithic else 0.0
        m2 = {
            "decenter": tuple(
                parent * self.dof(f"m2_decenter_{axis}") + self.dof(f"ref_m2_decenter_{axis}")
                for axis in "xy"
            )
            + (0.0,),
            "tilt": tuple(
                parent * self.dof(f"m2_tilt_{axis}") + self.dof(f"ref_m2_tilt_{axis}")
                for axis in "xy"
            )
            + (0.0,),
        }
        mirrors = scope.mirrors(
            m2=m2,
            m1_aperture=m1_section,
            m2_aperture=self.reference_section,
            despace=parent * self.dof("m2_despace"),
            radius_errors=(
                parent * self.dof("m1_radius_error"),
                parent * self.dof("m2_radius_error"),
            ),
            conic_errors=(
                parent * self.dof("m1_conic_error"),
                parent * self.dof("m2_conic_error"),
            ),
        )
        # The detector is common to both arms: a refocus moves it for the reference too.
        mirrors[-1] = _refocused(mirrors[-1], self.dof("focus"))
        pointing = self.reference_pointing
        line = self.delay_line.surfaces(
            self.delay_setting + self.dof("delay_error"),
            (pointing[0] + self.dof("fold_tilt_x"), pointing[1] + self.dof("fold_tilt_y")),
        )
        # The line sits in the collimated beam, its last mirror half way between M2 and M1.
        start = -scope.separation / 2 - self.delay_line.gap
        lead = _moved_to(line, start, scope.separation / 2)
        reference = OpticalSystem(
            (*lead, *mirrors, Surface(name="image")), 2 * self.reference_radius, (self.wavelength,)
        )
        return self._two_arms(main, reference, amplitude_ratio(2, 6, self.reflectivity), 6)


def section_on(
    system: OpticalSystem, index: int, center: tuple[float, float], radius: float
) -> CircularAperture:
    """Clear aperture on surface ``index`` around the beam through ``center`` (radius ``radius``).

    Traces the beam's chief ray and 16 rim rays to that surface and returns a circle through
    their local footprint with 20 % of margin: the off-axis section an optician would cut.
    """
    angles = np.linspace(0, 2 * np.pi, 16, endpoint=False)
    x = center[0] + np.concatenate([[0.0], radius * np.cos(angles)])
    y = center[1] + np.concatenate([[0.0], radius * np.sin(angles)])
    path = launch(system, x, y, record=True).path[index]
    local = system.frames[index].inverse().to_global(path)
    cx, cy = float(local[0][0]), float(local[1][0])
    reach = float(np.max(np.hypot(local[0] - cx, local[1] - cy)))
    return CircularAperture(1.2 * reach, 0.0, (cx, cy))


def _moved_to(line: list, start: float, to_next: float) -> list:
    """A delay line whose first mirror sits at ``z = start`` and last one ``to_next`` before
    the next surface; a leading coordinate break places it."""
    from dataclasses import replace

    from tiwfs.optics.raytrace.system import CoordinateBreak

    last = line[-1]
    return [
        CoordinateBreak(thickness=start, name="to delay line"),
        *line[:-1],
        replace(last, thickness=to_next),
    ]
