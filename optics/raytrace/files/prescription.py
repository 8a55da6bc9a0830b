"""Sequential prescriptions in TOML, laid out like a lens data editor.

Example (docs/raytrace.md has the full reference)::

    name = "Singlet"
    wavelength = "587.6 nm"               # or wavelengths = ["486.1 nm", "587.6 nm", ...]
    entrance_pupil_diameter = "25 mm"
    field_angles = ["0 deg", "1 deg"]     # y angles, or [x, y] pairs

    [[surface]]
    radius = "51.68 mm"
    thickness = "5 mm"
    material = "N-BK7"                    # "mirror", a glass name, an index, or a table
    semi_diameter = "15 mm"
    stop = true

    [[surface]]
    radius = "inf"
    thickness = "paraxial focus"          # the image distance solve

    [[surface]]                           # the last surface is the image surface

Keys of a ``[[surface]]`` table: ``name``, ``type`` (``"surface"`` or
``"coordinate_break"``), ``radius``, ``conic``, ``aspheric`` (a table ``r2 .. r16`` of
coefficients in SI units, e.g. ``r4 = "1e-3 m-3"``), ``thickness``, ``material``,
``semi_diameter``, ``inner_radius``, ``aperture_center`` (``[x, y]``), ``half_width_x`` and
``half_width_y`` (a rectangular aperture), ``decenter_x/y/z``, ``tilt_x/y/z``, ``after``
(``"return"``, ``"follow"``, ``"fold"``) and ``stop``.  Lengths and angles carry units; a bare
angle is in degrees.  Unknown keys and bad values raise
:class:`~tiwfs.optics.io.toml_input.InputError` naming the key, the value and the line.
"""

from __future__ import annotations

import math
from pathlib import Path

import astropy.units as u

from tiwfs.optics.io.toml_input import InputError, Section, TomlDocument
from tiwfs.optics.raytrace.materials import ConstantIndex, Sellmeier, glass
from tiwfs.optics.raytrace.paraxial import first_order
from tiwfs.optics.raytrace.surfaces import CircularAperture, RectangularAperture, Shape
from tiwfs.optics.raytrace.system import CoordinateBreak, Element, OpticalSystem, Surface

PARAXIAL_FOCUS = "paraxial focus"


def load_prescription(
    path: str | Path, wavelengths: tuple[float, float] | None = None
) -> OpticalSystem:
    """Read a prescription file into an :class:`~tiwfs.optics.raytrace.system.OpticalSystem`;
    ``wavelengths``: the range the user allows (metres), over the file's ``wavelength_limits``
    and the default 100 nm to 30 um."""
    return parse_prescription(TomlDocument.read(path, wavelengths))


def parse_prescription(document: TomlDocument) -> OpticalSystem:
    """Build the system described by a parsed prescription document."""
    top = Section(document, document.data)
    top.wavelength_limits()
    name = top.text("name", "")
    if top.has("wavelengths"):
        wavelengths = _list(top, "wavelengths", lambda s, k: s.wavelength(k))
    else:
        wavelengths = [top.wavelength("wavelength", required=True)]
    diameter = top.length("entrance_pupil_diameter", required=True)
    if not diameter > 0:
        raise top.error("entrance_pupil_diameter", "must be > 0")
    fields = [_field(top, value) for value in _entries(top, "field_angles", ["0 deg"])]
    tables = top.raw("surface", required=True)
    if not isinstance(tables, list) or not tables:
        raise top.error("surface", "expected one or more [[surface]] tables")
    top.reject_unknown()
    elements: list[Element] = []
    solve_at = None
    for index, table in enumerate(tables):
        section = Section(document, table, "surface", index)
        element, solve = read_element(section, wavelengths[0])
        elements.append(element)
        if solve:
            if solve_at is not None:
                raise section.error("thickness", "only one 'paraxial focus' solve is allowed")
            solve_at = index
    try:
        system = OpticalSystem(tuple(elements), diameter, tuple(wavelengths), tuple(fields), name)
    except ValueError as error:
        raise InputError(f"{document.source}: {error}") from None
    if solve_at is not None:
        system = _solve_focus(system, solve_at, document)
    return system


def _entries(section: Section, key: str, default: list | None = None) -> list:
    """The entries of a list-valued key, a non-empty list."""
    values = section.raw(key, default)
    if not isinstance(values, list) or not values:
        raise section.error(key, "expected a non-empty list")
    return values


def _list(section: Section, key: str, read) -> list:
    """Read each entry of a list-valued key with ``read(section, key)``."""
    return [read(section.with_value(key, value), key) for value in _entries(section, key)]


def _field(top: Section, value) -> tuple[float, float]:
    """A field angle: a y angle, or an ``[x, y]`` pair."""
    pair = value if isinstance(value, list) else [0.0, value]
    if len(pair) != 2:
        raise top.error("field_angles", "each entry is an angle or an [x, y] pair of angles")
    angles = []
    for entry in pair:
        angles.append(top.with_value("field_angles", entry).angle("field_angles"))
    if any(abs(a) >= math.pi / 2 for a in angles):
        raise top.error("field_angles", "field angles must be below 90 degrees")
    return angles[0], angles[1]


def _medium(section: Section):
    """``(mirror, medium)`` from the ``material`` key."""
    value = section.raw("material", "air")
    if isinstance(value, bool):
        raise section.error("material", "expected 'mirror', a glass name, an index or a table")
    if isinstance(value, int | float):
        try:
            return False, ConstantIndex(float(value))
        except ValueError as error:
            raise section.error("material", str(error)) from None
    if isinstance(value, dict):
        b, c = value.get("sellmeier_b"), value.get("sellmeier_c")
        if set(value) - {"sellmeier_b", "sellmeier_c", "name"} or not (
            isinstance(b, list) and isinstance(c, list) and len(b) == len(c) == 3
        ):
            raise section.error(
                "material", "a table needs sellmeier_b and sellmeier_c, 3 numbers each (um^2)"
            )
        return False, Sellmeier(str(value.get("name", "user")), tuple(b), tuple(c))
    text = str(value).strip()
    if text.lower() == "mirror":
        return True, ConstantIndex(1.0)
    if text.lower() == "air":
        return False, ConstantIndex(1.0, "air")
    try:
        return False, glass(text)
    except KeyError as error:
        raise section.error("material", error.args[0]) from None


def read_element(section: Section, wavelength: float) -> tuple[Element, bool]:
    """One ``[[surface]]`` table; also says whether its thickness is the focus solve.

    Also reads the surface tables of a design file's prescription lens
    (:mod:`tiwfs.configurations.design_file`).
    """
    kind = section.choice("type", ("surface", "coordinate_break"), "surface")
    name = section.text("name", "")
    decenter = tuple(section.length(f"decenter_{a}", 0.0) for a in "xyz")
    tilt = tuple(section.angle(f"tilt_{a}", 0.0) for a in "xyz")
    solve = section.raw("thickness") == PARAXIAL_FOCUS
    thickness = 0.0 if solve else section.length("thickness", 0.0)
    if kind == "coordinate_break":
        section.reject_unknown()
        return CoordinateBreak(decenter, tilt, thickness, name), solve
    radius = section.length("radius", math.inf, infinite=True)
    if radius == 0:
        raise section.error("radius", "must be non-zero (use 'inf' for a plane)")
    conic = section.number("conic", 0.0)
    aspheric = _aspheric(section)
    mirror, medium = _medium(section)
    aperture = _aperture(section)
    after = section.choice("after", ("return", "follow", "fold"), "return")
    stop = section.boolean("stop", False)
    section.reject_unknown()
    shape = Shape.from_radius(radius, conic, aspheric)
    surface = Surface(shape, thickness, medium, mirror, aperture, decenter, tilt, after, stop, name)
    return surface, solve


def _aspheric(section: Section) -> tuple[float, ...]:
    """Even aspheric coefficients ``r2 .. r16`` (SI: ``m^(1 - power)``)."""
    table = section.raw("aspheric", {})
    if not isinstance(table, dict):
        raise section.error("aspheric", "expected a table such as { r4 = '1e-3 m-3' }")
    powers = {}
    for key, value in table.items():
        power = int(key[1:]) if key[:1] == "r" and key[1:].isdigit() else 0
        if power not in range(2, 17, 2):
            raise section.error("aspheric", f"unknown term {key!r}: use r2, r4, ..., r16")
        unit = u.m ** (1 - power)
        powers[power] = section.with_value("aspheric", value).quantity("aspheric", unit)
    highest = max(powers, default=0)
    return tuple(powers.get(p, 0.0) for p in range(2, highest + 1, 2))


def _aperture(section: Section):
    """Circular / annular / decentred, or rectangular clear aperture; ``None`` when not given."""
    semi = section.length("semi_diameter", infinite=True)  # inf: unbounded, as exported
    inner = section.length("inner_radius", 0.0)
    half_x, half_y = section.length("half_width_x"), section.length("half_width_y")
    center = section.raw("aperture_center", [0.0, 0.0])
    if not isinstance(center, list) or len(center) != 2:
        raise section.error("aperture_center", "expected [x, y]")
    cx, cy = (section.with_value("aperture_center", c).length("aperture_center") for c in center)
    for key, value in (("semi_diameter", semi), ("inner_radius", inner)):
        if value is not None and value < 0:
            raise section.error(key, "must be >= 0")
    if (half_x is None) != (half_y is None):
        raise section.error("half_width_x", "a rectangle needs both half_width_x and half_width_y")
    if half_x is not None:
        if semi is not None:
            raise section.error("semi_diameter", "give a semi_diameter or half widths, not both")
        try:
            return RectangularAperture(half_x, half_y, (cx, cy))
        except ValueError as error:
            raise section.error("half_width_x", str(error)) from None
    if semi is None:
        if inner:
            raise section.error("inner_radius", "an obscuration needs a semi_diameter")
        return None
    try:
        return CircularAperture(semi, inner, (cx, cy))
    except ValueError as error:
        raise section.error("semi_diameter", str(error)) from None


def _solve_focus(system: OpticalSystem, index: int, document: TomlDocument) -> OpticalSystem:
    """Set the thickness of table ``index`` so that the next surface is at paraxial focus."""
    surfaces = system.surfaces
    element = system.elements[index]
    if not isinstance(element, Surface) or element is not surfaces[-2]:
        raise document.error(
            "thickness",
            PARAXIAL_FOCUS,
            "the focus solve belongs on the last surface before the image",
            "surface",
            index,
        )
    try:
        return paraxial_focus(system)
    except ValueError as error:  # afocal: there is no focus to solve for
        raise document.error("thickness", PARAXIAL_FOCUS, str(error), "surface", index) from None


def paraxial_focus(system: OpticalSystem) -> OpticalSystem:
    """``system`` with the thickness before its image surface set to the paraxial image
    distance at its primary wavelength: the ``"paraxial focus"`` solve, for numbers and casadi
    symbols alike (an optimisation re-solves it at every iterate).

    Raises
    ------
    ValueError
        For an afocal system (no focus to solve for).
    """
    last = len(system.surfaces) - 2
    data = first_order(system.replace_surface(last, thickness=0.0))
    return system.replace_surface(last, thickness=data.image_distance)


def focus_solve_index(document: TomlDocument) -> int | None:
    """The ``[[surface]]`` table (0-based) whose thickness is the ``"paraxial focus"`` solve,
    if any, of a parsed prescription document (the system keeps only the solved number)."""
    tables = document.data.get("surface", [])
    solves = (
        i
        for i, t in enumerate(tables)
        if isinstance(t, dict) and t.get("thickness") == PARAXIAL_FOCUS
    )
    return next(solves, None)
