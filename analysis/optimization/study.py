"""Optimisation study files (``optimize.toml``) of kind ``"design"``.

Example (``analysis/examples/optimize_achromat.toml`` is problem 1)::

    kind = "design"                 # "design" (default), "sensor" or "realign"
    design = "../../configurations/examples/intermediate_0p5m.toml"   # relative to this file
    arm = "reference_lens"          # the intermediate layout's reference lens
    wavelengths = ["600 nm", "625 nm", "650 nm", "675 nm", "700 nm"]
    grid = 16                       # pupil grid n (pixels across the pupil: n - 2)
    seed = 0                        # recorded: a design study draws nothing at random
    glass_pairs = [["N-BK7", "F2"], ["N-BK7", "N-SF11"]]   # optional, an outer loop

    [variables]                     # name = [lower, upper] with units; start: the design's
    "lens.1.curvature" = ["0 1/m", "3 1/m"]
    "lens.2.thickness" = ["50 mm", "1 m"]

    [objective]
    quantity = "rms_wfe"            # tiwfs.analysis.optimization.quantities
    removed = ["piston"]

    [[constraint]]
    quantity = "efl"
    equal = "telescope"            # or a length; also at_most / at_least
    tolerance = 1e-6               # relative

    [solver]
    max_iterations = 100
    tolerance = 1e-8

With ``arm = "reference_lens"`` variables are ``lens.K.FIELD`` (surface ``K`` of the
reference lens, 1-based; fields ``radius``, ``curvature``, ``conic``, ``thickness``,
``decenter_x/y/z``, ``tilt_x/y/z``).  With ``arm = "main"`` or ``"reference"`` they are the
layout's degrees of freedom (:mod:`tiwfs.configurations.degrees_of_freedom`; bounds in the
degree of freedom's unit), added to the design's own state, each ``[lower, upper]`` or
``{bounds = [lower, upper], start = value}`` (default start 0: the design as given).
``fields = [["0 deg", "0 deg"], ...]`` lists field angles (x, y) the objective covers.
Unknown keys, unknown variables or quantities, inverted bounds and a constraint without a
bound are :class:`~tiwfs.optics.toml_input.InputError` naming the file, the key and the line.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import astropy.units as u

from tiwfs.analysis.optimization.quantities import REMOVABLE, TWO_ARM, UNITS, Quantity
from tiwfs.optics.raytrace.symbolic import FIELDS
from tiwfs.optics.toml_input import InputError, Section, TomlDocument, read_text

#: Study kinds and the module (of this package) whose ``run_study`` runs each.
KIND_MODULES = {"design": "design", "sensor": "sensor_configuration", "realign": "realignment"}
KINDS = tuple(KIND_MODULES)
ARMS = ("reference_lens", "main", "reference")
#: Arms whose variables are the layout's degrees of freedom.
LAYOUT_ARMS = ("main", "reference")
#: The unit of each variable field's bounds.
FIELD_UNITS = {
    "radius": u.m,
    "curvature": u.m**-1,
    "conic": u.dimensionless_unscaled,
    "thickness": u.m,
    **{f"decenter_{a}": u.m for a in "xyz"},
    **{f"tilt_{a}": u.rad for a in "xyz"},
}
BOUND_KEYS = {"equal": "==", "at_most": "<=", "at_least": ">="}
MAX_GRID, MAX_ITERATIONS = 128, 10_000


@dataclass(frozen=True)
class VariableSpec:
    """A study variable with SI bounds: surface ``surface`` (1-based) and ``field`` of the
    reference lens, or (``surface`` 0) the degree of freedom ``field``, from ``start``."""

    name: str
    surface: int
    field: str
    lower: float
    upper: float
    unit: str
    start: float | None = None


@dataclass(frozen=True)
class ConstraintSpec:
    """``quantity kind bound`` (``bound`` None: the telescope's EFL), relative tolerance."""

    name: str
    quantity: Quantity
    kind: str
    bound: float | None
    tolerance: float


@dataclass(frozen=True)
class DesignStudy:
    """A parsed ``design`` study."""

    source: str
    text: str
    design_path: Path
    design_text: str
    arm: str
    wavelengths: tuple[float, ...]
    fields: tuple[tuple[float, float], ...]
    grid: int
    seed: int
    glass_pairs: tuple[tuple[str, str], ...]
    variables: tuple[VariableSpec, ...]
    objective: Quantity
    constraints: tuple[ConstraintSpec, ...]
    max_iterations: int
    tolerance: float


def read_kind(path: str | Path) -> tuple[str, TomlDocument]:
    """The study's ``kind`` and its parsed document."""
    document = TomlDocument.read(path)
    kind = Section(document, document.data).choice("kind", KINDS, "design")
    return kind, document


def _quantity(section: Section, wavelength: float, layout: Any) -> Quantity:
    """A quantity table's ``quantity`` and its parameters (``layout``: the design of a
    degree-of-freedom study, None for the reference lens)."""
    name = section.choice("quantity", tuple(UNITS), None)
    if name is None:
        raise section.error("quantity", f"missing: one of {', '.join(UNITS)}")
    if name in TWO_ARM and layout is None:
        raise section.error("quantity", f"{name} needs both arms: arm = 'main' or 'reference'")
    if name == "coupling_efficiency" and not hasattr(layout, "coupling"):
        raise section.error(
            "quantity", f"the {layout.KIND} layout has no fibre coupling (Michelson only)"
        )
    removed = section.raw("removed", ["piston"])
    if not isinstance(removed, list) or any(m not in REMOVABLE for m in removed):
        raise section.error("removed", f"expected a list of {', '.join(REMOVABLE)}")
    modes = sorted({j for m in ["piston", *removed] for j in REMOVABLE[m]})
    return Quantity(
        name,
        removed=tuple(modes),
        term=section.integer("term", 4, minimum=1, maximum=66),
        case=section.integer("case", 0, minimum=0),
        wavelength=section.wavelength("wavelength", wavelength),
        surface=section.integer("surface", 1, minimum=1, maximum=100),
    )


def _bounds(section: Section, key: str, value: Any, unit: u.UnitBase) -> tuple[float, float]:
    """``[lower, upper]`` of ``key`` in ``unit`` (SI), lower below upper."""
    if not isinstance(value, list) or len(value) != 2:
        raise section.error(key, "expected [lower, upper] with units, e.g. ['0 1/m', '3 1/m']")
    lower, upper = (section.with_value(key, v).quantity(key, unit) for v in value)
    if not lower < upper:
        raise section.error(key, f"lower bound {lower:g} must be below upper bound {upper:g}")
    return lower, upper


def _lens_variable(section: Section, key: str) -> VariableSpec:
    parts = key.split(".")
    if len(parts) != 3 or parts[0] != "lens" or not parts[1].isdigit() or parts[2] not in FIELDS:
        raise section.error(
            key, f"unknown variable: expected lens.K.FIELD, FIELD one of {', '.join(FIELDS)}"
        )
    unit = FIELD_UNITS[parts[2]]
    lower, upper = _bounds(section, key, section.raw(key), unit)
    return VariableSpec(key, int(parts[1]), parts[2], lower, upper, unit.to_string())


def _dof_variable(section: Section, key: str, registry: Mapping) -> VariableSpec:
    """A degree of freedom ``key = [lower, upper]`` or ``{bounds = [...], start = ...}``."""
    if key not in registry:
        raise section.error(key, f"unknown degree of freedom; known: {', '.join(registry)}")
    unit = registry[key].unit
    value, start = section.raw(key), None
    if isinstance(value, dict):
        entry = Section(section.document, value, f"variables.{key}")
        value = entry.raw("bounds", required=True)
        if entry.has("start"):
            start = entry.quantity("start", unit)
        entry.reject_unknown()
    lower, upper = _bounds(section, key, value, unit)
    if start is not None and not lower <= start <= upper:
        raise section.error(key, f"start {start:g} outside the bounds [{lower:g}, {upper:g}]")
    return VariableSpec(key, 0, key, lower, upper, unit.to_string() or "1", start)


def _variables(section: Section, registry: Mapping | None) -> tuple[VariableSpec, ...]:
    """The ``[variables]`` table: lens fields (``registry`` None) or degrees of freedom."""
    specs = [
        _lens_variable(section, key) if registry is None else _dof_variable(section, key, registry)
        for key in list(section.values)
    ]
    if not specs:
        raise section.error("variables", "a study needs at least one variable")
    return tuple(specs)


def _fields(top: Section) -> tuple[tuple[float, float], ...]:
    """``fields = [[x, y], ...]``: field angles in radians (a bare number is degrees)."""
    raw = top.raw("fields", [[0.0, 0.0]])
    if not isinstance(raw, list) or not raw or any(not isinstance(f, list) or len(f) != 2
                                                   for f in raw):  # fmt: skip
        raise top.error("fields", "expected a list of [x, y] angles, e.g. [['0 deg', '0 deg']]")
    fields = tuple(
        tuple(top.with_value("fields", a).angle("fields") for a in field) for field in raw
    )
    if any(abs(a) >= math.pi / 2 for field in fields for a in field):
        raise top.error("fields", "field angles must be below 90 degrees")
    return fields


def _constraints(document: TomlDocument, tables: Any, wavelength: float, layout: Any) -> tuple:
    if not isinstance(tables, list):
        tables = []
    specs = []
    for index, table in enumerate(tables):
        section = Section(document, table, "constraint", index)
        quantity = _quantity(section, wavelength, layout)
        given = [key for key in BOUND_KEYS if section.has(key)]
        if len(given) != 1:
            raise section.error("quantity", "give exactly one of equal, at_most, at_least")
        key = given[0]
        unit = u.m if quantity.unit == "m" else u.dimensionless_unscaled
        if section.raw(key) == "telescope" and quantity.name == "efl" and key == "equal":
            bound = None
        else:
            bound = section.quantity(key, unit)
        tolerance = section.number("tolerance", 1e-6, minimum=0.0, strict=True, maximum=1.0)
        section.reject_unknown()
        name = f"{quantity.name}" + (f"_{quantity.surface}" if "thickness" in quantity.name else "")
        specs.append(ConstraintSpec(name, quantity, BOUND_KEYS[key], bound, tolerance))
    names = [s.name for s in specs]
    repeated = sorted({n for n in names if names.count(n) > 1})
    if repeated:
        raise InputError(f"{document.source}: constraint(s) {repeated} given twice")
    return tuple(specs)


def parse_design_study(document: TomlDocument, path: Path) -> DesignStudy:
    """A ``design`` study from its parsed document (``path``: where it was read)."""
    top = Section(document, document.data)
    top.choice("kind", KINDS, "design")
    design_path = (path.parent / str(top.raw("design", required=True))).resolve()
    if not design_path.is_file():
        raise top.error("design", f"no such design file {design_path}")
    arm = top.choice("arm", ARMS, "reference_lens")
    layout = registry = None
    if arm in LAYOUT_ARMS:
        from tiwfs.configurations.design_file import load_design

        layout = load_design(design_path)
        registry = layout.degrees_of_freedom
    raw_wavelengths = top.raw("wavelengths", ["632.8 nm"])
    if not isinstance(raw_wavelengths, list) or not raw_wavelengths:
        raise top.error("wavelengths", "expected a non-empty list such as ['600 nm', '700 nm']")
    wavelengths = tuple(
        top.with_value("wavelengths", w).wavelength("wavelengths") for w in raw_wavelengths
    )
    pairs = top.raw("glass_pairs", [])
    if not isinstance(pairs, list) or any(not isinstance(p, list) or len(p) != 2 for p in pairs):
        raise top.error("glass_pairs", "expected a list of [front, rear] glass names")
    from tiwfs.optics.raytrace.materials import glass

    for pair in pairs:
        for name in pair:
            try:
                glass(str(name))
            except KeyError as error:
                raise top.error("glass_pairs", error.args[0]) from None
    centre = wavelengths[len(wavelengths) // 2]
    objective = top.subtable("objective", required=True)
    quantity = _quantity(objective, centre, layout)
    objective.reject_unknown()
    solver = top.subtable("solver")
    study = DesignStudy(
        source=str(path),
        text=read_text(path),
        design_path=design_path,
        design_text=read_text(design_path),
        arm=arm,
        wavelengths=wavelengths,
        fields=_fields(top),
        grid=top.integer("grid", 16, minimum=4, maximum=MAX_GRID),
        seed=top.integer("seed", 0, minimum=0),
        glass_pairs=tuple((str(a), str(b)) for a, b in pairs),
        variables=_variables(top.subtable("variables", required=True), registry),
        objective=quantity,
        constraints=_constraints(document, top.raw("constraint", []), centre, layout),
        max_iterations=solver.integer("max_iterations", 100, minimum=1, maximum=MAX_ITERATIONS),
        tolerance=solver.number("tolerance", 1e-8, minimum=0.0, strict=True, maximum=1.0),
    )
    solver.reject_unknown()
    top.text("name", "")
    top.reject_unknown()
    if not math.isfinite(study.tolerance):
        raise solver.error("tolerance", "must be finite")
    return study
