"""Layout designs in TOML: a telescope, a reference arm, and optionally a perturbation.

Top-level keys: ``layout`` (``"fizeau"``, ``"intermediate"`` or ``"michelson"``), ``name``,
``wavelength``, ``baseline``, ``reference_diameter``, ``reflectivity``, ``monolithic``
(Fizeau); tables ``[telescope]``, ``[delay_line]`` (Fizeau, intermediate), ``[telephoto]``
(intermediate: thin-lens focal lengths, or ``[[telephoto.surface]]`` prescription tables),
``[auxiliary_telescope]``, ``[fiber]`` and ``[injection]`` (Michelson), ``[perturbation]``.
Lengths and angles carry units (``"0.5 m"``, ``"100 um"``); docs/configurations.md lists
every key.  Unknown keys and bad values raise :class:`~tiwfs.optics.io.toml_input.InputError` naming
the key, the value and the line.
"""

from __future__ import annotations

import re
from collections.abc import Callable, Iterable
from dataclasses import fields
from functools import partial
from pathlib import Path
from typing import Any

import astropy.units as u

from tiwfs.configurations.degrees_of_freedom import DegreeOfFreedom
from tiwfs.configurations.elements import DelayLine
from tiwfs.configurations.fiber import AuxiliaryTelescope, SingleModeFiber
from tiwfs.configurations.fizeau import FizeauLayout
from tiwfs.configurations.intermediate import IntermediateLayout, LensPrescription, Telephoto
from tiwfs.configurations.layout import Layout
from tiwfs.configurations.michelson import MichelsonLayout
from tiwfs.configurations.telescope import Telescope
from tiwfs.optics.io.toml_input import InputError, Section, TomlDocument
from tiwfs.optics.pupil.support import MAX_SEGMENT_RINGS, MAX_SPIDERS, PupilSupport
from tiwfs.optics.raytrace.materials import glass
from tiwfs.optics.raytrace.prescription import read_element
from tiwfs.optics.raytrace.system import Surface

#: Cap on the reflections a design may ask for (the support counts' caps, MAX_SPIDERS and
#: MAX_SEGMENT_RINGS, live with the support in tiwfs.optics.pupil.support).
MAX_REFLECTIONS = 100

LAYOUTS = {"fizeau": FizeauLayout, "intermediate": IntermediateLayout, "michelson": MichelsonLayout}


def load_design(path: str | Path, wavelengths: tuple[float, float] | None = None) -> Layout:
    """Read a design file into a layout; ``wavelengths``: the range of wavelengths the user
    allows (metres), over the file's ``wavelength_limits`` and the default 100 nm to 30 um."""
    return parse_design(TomlDocument.read(path, wavelengths))


def _checked(section: Section, key: str, build, fields: Iterable[str] = ()):
    """Run a constructor, turning its ValueError into an error naming a key of the section:
    the one of ``fields`` its message names first, else ``key``."""
    try:
        return build()
    except ValueError as error:
        raise section.error(_named_field(str(error), fields, key), str(error)) from None


def _named_field(message: str, names: Iterable[str], default: str) -> str:
    """The field a constructor's message names first (``"delay line gap must be > 0 m"``
    blames ``gap``), else ``default``: the error points at the key to fix."""
    found = [(m.start(), name) for name in names if (m := re.search(rf"\b{name}\b", message))]
    return min(found)[1] if found else default


def _support(section: Section) -> PupilSupport:
    """The telescope's pupil support; an error names the key its check names."""
    diameter = section.length("diameter", required=True, minimum=0.0, strict=True)
    values = {
        "obscuration": section.number("obscuration", 0.0, minimum=0.0),
        "spiders": section.integer("spiders", 0, maximum=MAX_SPIDERS),
        "spider_width": section.length("spider_width", 0.0, minimum=0.0, maximum=diameter),
        "segment_rings": section.integer("segment_rings", 0, maximum=MAX_SEGMENT_RINGS),
        "segment_gap": section.length("segment_gap", 0.0, minimum=0.0, maximum=diameter),
    }
    # PupilSupport's messages begin with the field they reject.
    return _checked(section, "obscuration", lambda: PupilSupport(**values), values)


def _telescope(section: Section) -> Telescope:
    support = _support(section)
    diameter = section.length("diameter")
    if section.has("m1_radius"):
        values = {
            k: section.length(k, required=True)
            for k in ("m1_radius", "m2_radius", "separation", "back_focus")
        }
        conics = {k: section.number(k, required=True) for k in ("m1_conic", "m2_conic")}
        section.reject_unknown()
        return _checked(
            section,
            "m1_radius",
            lambda: Telescope(
                diameter,
                values["m1_radius"],
                conics["m1_conic"],
                values["m2_radius"],
                conics["m2_conic"],
                values["separation"],
                values["back_focus"],
                support,
            ),
        )
    focal = section.length("focal_length", required=True)
    primary = section.length("primary_focal_length", required=True)
    back = section.length("back_focus", required=True)
    kind = section.choice("kind", ("ritchey-chretien", "cassegrain"), "ritchey-chretien")
    section.reject_unknown()
    return _checked(
        section,
        "focal_length",
        lambda: Telescope.design(diameter, focal, primary, back, kind, support),
    )


#: Reads ``key`` of a section, ``default`` when absent: a :class:`Section` reader.
Reader = Callable[[Section, str, Any], Any]


def _glass_name(section: Section, key: str, default: str) -> str:
    """A catalogue glass name, checked against the catalogue."""
    name = str(section.raw(key, default))
    try:
        glass(name)
    except KeyError as error:
        raise section.error(key, error.args[0]) from None
    return name


def _noll_table(section: Section, key: str, default: dict) -> dict[int, float]:
    """A table of Noll index = RMS length (``{ 4 = '30 nm' }``), metres."""
    table = section.raw(key, default)
    if not isinstance(table, dict):
        raise section.error(key, "expected a table of Noll index = RMS, e.g. { 4 = '30 nm' }")
    terms = {}
    for index, value in table.items():
        if not index.isdigit() or int(index) < 1:
            raise section.error(key, f"Noll index {index!r} must be an integer >= 1")
        terms[int(index)] = section.with_value(key, value).length(key)
    return terms


#: How the tables of the optional parts are read: the key a constructor error is reported on,
#: and the readers of the fields that are not lengths.
PARTS: dict[type, tuple[str, dict[str, Reader]]] = {
    DelayLine: ("stroke", {}),
    Telephoto: ("front_focal_length", {"front_glass": _glass_name, "rear_glass": _glass_name}),
    AuxiliaryTelescope: (
        "diameter",
        {
            "obscuration": partial(Section.number, minimum=0.0, maximum=1.0),
            "wfe": _noll_table,
            "reflections": partial(Section.integer, minimum=0, maximum=MAX_REFLECTIONS),
        },
    ),
    SingleModeFiber: (
        "mode_field_diameter",
        {
            "group_index": partial(Section.number, minimum=1.0, maximum=10.0),  # no glass > 4
            # Fibres disperse below ~1e3 ps / (nm km) and lose below ~1 dB/m (plastic): the
            # bounds (1e4 ps / (nm km), 1 dB/m) catch a bare number taken as SI by mistake.
            "dispersion": lambda s, key, default: s.quantity(
                key, u.s / u.m**2, default, minimum=-1e-2, maximum=1e-2
            ),
            "attenuation": lambda s, key, default: s.quantity(
                key, u.dB / u.m, default, minimum=0.0, maximum=1.0
            ),
        },
    ),
}


def _part(section: Section, part: type) -> Any:
    """A part (a dataclass of :data:`PARTS`, built as ``part(**values)``) read from its table.

    Each field is read with its reader in :data:`PARTS`, a length by default, the part's own
    default standing in for an absent key; then unknown keys are refused, and a
    ``ValueError`` of the constructor is reported on the field it names, else on the part's
    blamed key.
    """
    blamed, readers = PARTS[part]
    defaults = part()
    values = {
        f.name: readers.get(f.name, Section.length)(section, f.name, getattr(defaults, f.name))
        for f in fields(part)
    }
    section.reject_unknown()
    return _checked(section, blamed, lambda: part(**values), values)


def _lens_prescription(section: Section, wavelength: float) -> LensPrescription:
    """A ``[telephoto]`` given as ``[[telephoto.surface]]`` tables (``tiwfs trace``'s keys)."""
    tables = section.raw("surface")
    if not isinstance(tables, list) or not tables:
        raise section.error("surface", "expected one or more [[telephoto.surface]] tables")
    section.reject_unknown()
    surfaces, solves = [], []
    for index, table in enumerate(tables):
        table_section = Section(section.document, table, "telephoto.surface", index)
        element, solve = read_element(table_section, wavelength)
        if not isinstance(element, Surface) or element.mirror:
            raise table_section.error("type", "a reference lens holds refracting surfaces only")
        if solve and index != len(tables) - 1:
            raise table_section.error(
                "thickness", "the 'paraxial focus' solve belongs on the last lens surface"
            )
        surfaces.append(element)
        solves.append(solve)
    return _checked(
        section, "surface", lambda: LensPrescription(tuple(surfaces), focus_solve=solves[-1])
    )


def _perturbation(
    section: Section, layout_class: type[Layout], telescope: Telescope
) -> dict[str, float]:
    known = layout_class.registry(telescope)
    values = {}
    for key in list(section.values):
        if key not in known:
            names = ", ".join(sorted(known))
            raise section.error(key, f"unknown degree of freedom; known: {names}")
        values[key] = read_dof(section, key, known[key])
    return values


def read_dof(section: Section, key: str, dof: DegreeOfFreedom) -> float:
    """The value of ``key`` for the degree of freedom ``dof``, in its SI unit (``dof.unit``).

    An angle takes a unit (``"1 arcsec"``), or a bare number in degrees, as everywhere in
    tiwfs input files; a length takes a unit (a bare number other than 0 is refused); a
    dimensionless degree of freedom (a conic error) takes a bare number.
    """
    if dof.unit == u.rad:
        return section.angle(key)
    if dof.unit == u.m:
        return section.length(key)
    return section.number(key)


def _transmission(section: Section) -> float:
    """A lens' ``lens_transmission``, a fraction in [0, 1]."""
    return section.number("lens_transmission", 0.995, minimum=0.0, maximum=1.0)


def parse_design(document: TomlDocument) -> Layout:
    """Build the layout a parsed design document describes."""
    top = Section(document, document.data)
    top.wavelength_limits()
    kind = top.choice("layout", tuple(LAYOUTS), None)
    if kind is None:
        raise top.missing("layout", f" (one of {', '.join(LAYOUTS)})")
    layout_class = LAYOUTS[kind]
    common = {
        "telescope": _telescope(top.subtable("telescope", required=True)),
        "baseline": top.length("baseline", required=True, minimum=0.0, strict=True),
        "reference_radius": 0.5
        * top.length("reference_diameter", required=True, minimum=0.0, strict=True),
        "wavelength": top.wavelength("wavelength", 632.8e-9),
        "reflectivity": top.number("reflectivity", 0.97, minimum=0.0, strict=True, maximum=1.0),
    }
    top.text("name", "")
    if kind in ("fizeau", "intermediate"):
        section = top.subtable("delay_line")
        section.raw("setting")  # read below, bounded by the stroke
        common["delay_line"] = _part(section, DelayLine)
        half = common["delay_line"].stroke / 2  # settings lie within +-stroke / 2
        common["delay_setting"] = section.length("setting", 0.0, minimum=-half, maximum=half)
    if kind == "fizeau":
        common["monolithic"] = top.boolean("monolithic", True)
    if kind == "intermediate":
        section = top.subtable("telephoto")
        common["lens_transmission"] = _transmission(section)
        common["periscope_lead"] = section.length("periscope_lead", 0.2)
        if section.has("surface"):
            common["telephoto"] = _lens_prescription(
                section, top.wavelength("wavelength", 632.8e-9)
            )
        else:
            common["telephoto"] = _part(section, Telephoto)
    if kind == "michelson":
        common["auxiliary"] = _part(top.subtable("auxiliary_telescope"), AuxiliaryTelescope)
        common["fiber"] = _part(top.subtable("fiber"), SingleModeFiber)
        section = top.subtable("injection")
        # w / r beyond 10: the Gaussian overfills the lens a hundredfold (and overflows).
        common["beam_ratio"] = section.number(
            "beam_ratio", 1 / 1.1209, minimum=0.0, strict=True, maximum=10.0
        )
        common["lens_transmission"] = _transmission(section)
        common["periscope_lead"] = section.length("periscope_lead", 0.6)
        stroke = section.length("stretcher_stroke", 1e-3, minimum=0.0)
        common["stretcher_stroke"] = stroke  # a setting lies within +-stroke / 2
        common["stretcher_setting"] = section.length(
            "stretcher_setting", 0.0, minimum=-stroke / 2, maximum=stroke / 2
        )
        section.reject_unknown()
    common["perturbation"] = _perturbation(
        top.subtable("perturbation"), layout_class, common["telescope"]
    )
    top.reject_unknown()
    try:
        return layout_class(**common)
    except ValueError as error:
        raise InputError(f"{document.source}: {error}") from None
