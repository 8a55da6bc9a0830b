"""Degrees of freedom as data: the name, unit and meaning of each perturbation of a layout.

A layout's perturbation maps names to SI floats; the registry here says, for each name, the
unit that float is in (:data:`astropy.units.m`, :data:`~astropy.units.rad` or dimensionless),
what it means and which element it moves.  Input files read a value by its unit
(:func:`tiwfs.configurations.design_file.read_dof`), so no unit is parsed from prose.

The registries of the three layouts are built from the groups below: :data:`MAIN` (the
telescope, every layout), :data:`DELAY_LINE` (Fizeau and intermediate) and each layout's own;
a segmented M1 adds :func:`segment_pistons`.
"""

from __future__ import annotations

from collections.abc import Iterator, Mapping
from dataclasses import dataclass
from functools import lru_cache

import astropy.units as u

#: The units a degree of freedom's SI float may be in.
UNITS = (u.m, u.rad, u.dimensionless_unscaled)


@dataclass(frozen=True)
class DegreeOfFreedom:
    """One named perturbation of a layout.

    Parameters
    ----------
    name : str
        Its key in a perturbation (a Python identifier: ``layout.perturbed(name=value)``).
    unit : astropy.units.UnitBase
        The unit of its value: ``u.m``, ``u.rad`` or ``u.dimensionless_unscaled``.
    description : str
        What a positive value does, in one line.
    element : str
        The part of the instrument it moves or deforms (``"M2"``, ``"delay line"``).

    Raises
    ------
    ValueError
        If ``name`` is not an identifier or ``unit`` is not one of the astropy units of
        :data:`UNITS`.
    """

    name: str
    unit: u.UnitBase
    description: str
    element: str

    def __post_init__(self) -> None:
        if not self.name.isidentifier():
            raise ValueError(f"name must be a Python identifier, got {self.name!r}")
        if not (isinstance(self.unit, u.UnitBase) and any(self.unit == x for x in UNITS)):
            raise ValueError(
                f"unit of {self.name} must be astropy's m, rad or dimensionless (SI), "
                f"got {self.unit!r}"
            )


class DegreesOfFreedom(Mapping[str, DegreeOfFreedom]):
    """An immutable registry of degrees of freedom by name, in the order given.

    Parameters
    ----------
    *members : DegreeOfFreedom or DegreesOfFreedom
        Degrees of freedom, or registries whose members are taken in their order.

    Raises
    ------
    ValueError
        If two members share a name.
    """

    def __init__(self, *members: DegreeOfFreedom | DegreesOfFreedom) -> None:
        entries: dict[str, DegreeOfFreedom] = {}
        for member in members:
            for dof in member.values() if isinstance(member, DegreesOfFreedom) else (member,):
                if dof.name in entries:
                    raise ValueError(f"degree of freedom {dof.name!r} is registered twice")
                entries[dof.name] = dof
        self._entries = entries

    def __getitem__(self, name: str) -> DegreeOfFreedom:
        return self._entries[name]

    def __iter__(self) -> Iterator[str]:
        return iter(self._entries)

    def __len__(self) -> int:
        return len(self._entries)

    def __or__(self, other: DegreesOfFreedom) -> DegreesOfFreedom:
        """Both registries, ``self``'s members first (names must not repeat)."""
        if not isinstance(other, DegreesOfFreedom):
            return NotImplemented
        return DegreesOfFreedom(self, other)

    def __repr__(self) -> str:
        return f"DegreesOfFreedom({', '.join(self._entries)})"


def _along_xy(stem: str, unit: u.UnitBase, description: str, element: str) -> DegreesOfFreedom:
    """``stem_x`` and ``stem_y``, their description with ``{axis}`` filled in."""
    return DegreesOfFreedom(
        *(
            DegreeOfFreedom(f"{stem}_{axis}", unit, description.format(axis=axis), element)
            for axis in "xy"
        )
    )


#: The telescope's own errors and the common detector: every layout.
MAIN = DegreesOfFreedom(
    _along_xy("m2_decenter", u.m, "M2 decenter along {axis}", "M2"),
    _along_xy("m2_tilt", u.rad, "M2 tilt about {axis}", "M2"),
    DegreeOfFreedom("m2_despace", u.m, "M1-M2 gap lengthened", "M2"),
    DegreeOfFreedom("m1_radius_error", u.m, "M1 radius error", "M1"),
    DegreeOfFreedom("m1_conic_error", u.dimensionless_unscaled, "M1 conic error", "M1"),
    DegreeOfFreedom("m2_radius_error", u.m, "M2 radius error", "M2"),
    DegreeOfFreedom("m2_conic_error", u.dimensionless_unscaled, "M2 conic error", "M2"),
    DegreeOfFreedom(
        "focus", u.m, "common image plane (the detector) moved along the light", "detector"
    ),
)

#: The trombone delay line of the Fizeau and intermediate layouts.
DELAY_LINE = DegreesOfFreedom(
    DegreeOfFreedom("delay_error", u.m, "optical delay error of the delay line", "delay line"),
    _along_xy("fold_tilt", u.rad, "tilt of the first delay-line mirror about {axis}", "delay line"),
)

FIZEAU = (
    MAIN
    | DELAY_LINE
    | DegreesOfFreedom(
        _along_xy("ref_m2_decenter", u.m, "reference M2' section decenter along {axis}", "M2'"),
        _along_xy(
            "ref_m2_tilt",
            u.rad,
            "reference M2' section tilt about {axis} (about the parent vertex)",
            "M2'",
        ),
    )
)

INTERMEDIATE = (
    MAIN
    | DELAY_LINE
    | DegreesOfFreedom(
        _along_xy(
            "periscope_tilt", u.rad, "tilt of the first periscope fold about {axis}", "periscope"
        ),
        _along_xy("lens_decenter", u.m, "telephoto front group decenter along {axis}", "telephoto"),
        DegreeOfFreedom("lens_despace", u.m, "telephoto group separation error", "telephoto"),
    )
)

MICHELSON = MAIN | DegreesOfFreedom(
    DegreeOfFreedom(
        "stretch_error", u.m, "optical delay error of the fibre stretcher", "fibre stretcher"
    ),
    _along_xy("injection_offset", u.m, "fibre offset from the AT focus along {axis}", "fibre"),
    DegreeOfFreedom(
        "aux_defocus", u.m, "AT defocus, Noll Z4 coefficient, RMS", "auxiliary telescope"
    ),
    DegreeOfFreedom("aux_coma", u.m, "AT coma, Noll Z8 coefficient, RMS", "auxiliary telescope"),
    _along_xy(
        "periscope_tilt",
        u.rad,
        "tilt of the first injection fold about {axis}",
        "injection periscope",
    ),
)


@lru_cache(maxsize=16)
def segment_pistons(count: int) -> DegreesOfFreedom:
    """``segment_piston_0`` ... ``segment_piston_{count - 1}``: one piston per M1 segment.

    ``k`` numbers the segments as :class:`~tiwfs.optics.pupil.apertures.HexSegmentedPupil` does (0
    is the centre).  The value is the wavefront's OPD piston: a mirror piston ``p`` gives
    ``2 p``.

    Raises
    ------
    ValueError
        If ``count`` is negative.
    """
    if count < 0:
        raise ValueError(f"count must be >= 0 segments, got {count}")
    return DegreesOfFreedom(
        *(
            DegreeOfFreedom(
                f"segment_piston_{k}",
                u.m,
                f"wavefront OPD piston of M1 segment {k} (a mirror piston p gives 2p)",
                f"M1 segment {k}",
            )
            for k in range(count)
        )
    )
