"""The ``kind = "sensor"`` study file of ``tiwfs optimize`` (issue 12, problem 2).

Keys (lengths and times with their unit; errors name the key and its line)::

    kind = "sensor"
    name = "..."
    design = "../../configurations/examples/fizeau_0p5m.toml"   # relative to this file
    seed = 1                                  # noise draws of the sweeps and the check

    [star]        magnitude, band ("R"), exposure ("1 s"), throughput (0, 1]
    [settings]    n, pupil_samples, method: the Fourier engine, as in a tolerance study
    [reference_aberration]   Noll index = "25 nm": the WFE the sensor measures
    [model]       delay_residual ("1 um"), spectral_samples (9), margin (0.02 of 3R + r)
    [variables]   reference_ratio = [low, high], baseline = ["0.8 m", "1.25 m"],
                  bandwidth = ["3 nm", "120 nm"]  (bounds)
    [sweep]       reference_ratios, baseline_ratios, bandwidth_fractions, photons, seeds
    [verify]      step (0.2), seeds (6), tolerance (0.1)
    [solver]      max_iterations (200)

:func:`load_sensor_study` gives a :class:`SensorStudy`.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path

import astropy.units as u

from tiwfs.analysis.optimization.sensor.laws import Conditions, Star, Sweep
from tiwfs.analysis.optimization.sensor.solve import Bounds
from tiwfs.analysis.optimization.solver.study_file import study_section
from tiwfs.analysis.tolerancing.study import _settings
from tiwfs.configurations.design_file import load_design
from tiwfs.optics.io.toml_input import Section, TomlDocument
from tiwfs.optics.propagation.source import BANDS, get_band
from tiwfs.optics.retrieval.retriever import METHODS

#: Methods whose lobes must stay apart (``B > 3R + r``): the constraint the study applies.
SEPARATED = tuple(m for m in METHODS if not m.startswith("phase-shift"))


@dataclass(frozen=True)
class SensorStudy:
    """A parsed sensor study: what the sweeps and the optimizer need, and its text."""

    name: str
    conditions: Conditions
    bounds: Bounds
    sweep: Sweep
    seed: int
    verify_seeds: int
    step: float
    tolerance: float
    max_iterations: int
    design_path: Path
    text: str


def load_sensor_study(study: Mapping | TomlDocument, study_path: Path) -> SensorStudy:
    """Read the study's tables (``study`` the parsed file, ``study_path`` its path)."""
    top = study_section(study, study_path)
    document = top.document
    top.choice("kind", ("sensor",))
    design_path = (Path(study_path).parent / str(top.raw("design", required=True))).resolve()
    if not design_path.is_file():
        raise top.error("design", f"no such design file {design_path}")
    layout = load_design(design_path)
    name = top.text("name", Path(study_path).stem)
    seed = top.integer("seed", 0, maximum=2**32 - 1)
    settings_section = top.subtable("settings")
    settings = _settings(settings_section, top.subtable("reference_aberration"), layout.wavelength)
    if settings.method not in SEPARATED:
        raise settings_section.error("method", f"the sensor study constrains B > 3R + r: use "
                                     f"one of {', '.join(SEPARATED)}")  # fmt: skip
    if settings.photons is not None or settings.bandwidth:
        raise settings_section.error(
            "photons" if settings.photons is not None else "bandwidth",
            "set by the study (the star and the bandwidth variable), not in [settings]",
        )
    model = top.subtable("model")
    conditions = Conditions(
        layout,
        settings,
        _star(top.subtable("star", required=True)),
        model.length("delay_residual", 0.0, minimum=0.0, maximum=1e-3),
        model.integer("spectral_samples", 9, minimum=3, maximum=41),
    )
    margin = model.number("margin", 0.02, minimum=0.0, maximum=1.0)
    model.reject_unknown()
    bounds = _bounds(top.subtable("variables", required=True), conditions, margin)
    sweep, verify, solver = (top.subtable(k) for k in ("sweep", "verify", "solver"))
    result = SensorStudy(
        name=name, conditions=conditions, bounds=bounds, sweep=_sweep(sweep), seed=seed,
        verify_seeds=verify.integer("seeds", 6, minimum=1, maximum=100),
        step=verify.number("step", 0.2, minimum=0.0, strict=True, maximum=0.5),
        tolerance=verify.number("tolerance", 0.1, minimum=0.0, maximum=1.0),
        max_iterations=solver.integer("max_iterations", 200, minimum=1, maximum=10000),
        design_path=design_path, text="\n".join(document.lines),
    )  # fmt: skip
    for section in (verify, solver, top):
        section.reject_unknown()
    return result


def _star(section: Section) -> Star:
    band = section.text("band", required=True)
    if band not in BANDS:
        raise section.error("band", f"expected one of {', '.join(BANDS)}")
    star = Star(
        section.number("magnitude", required=True, minimum=-30.0, maximum=40.0),
        band,
        section.quantity("exposure", u.s, required=True, minimum=0.0),
        section.number("throughput", 1.0, minimum=0.0, strict=True, maximum=1.0),
    )
    if not star.exposure > 0:
        raise section.error("exposure", "must be > 0 s")
    section.reject_unknown()
    return star


def _pair(section: Section, key: str, read) -> tuple[float, float]:
    """A ``[low, high]`` bound pair read entry by entry; inverted or equal bounds refused."""
    value = section.raw(key, required=True)
    if not isinstance(value, list) or len(value) != 2:
        raise section.error(key, "expected [lower, upper]")
    low, high = (read(section.with_value(key, entry), key) for entry in value)
    if not low < high:
        raise section.error(key, f"the lower bound {low:g} must be below the upper {high:g}")
    return low, high


def _bounds(section: Section, conditions: Conditions, margin: float) -> Bounds:
    """The variables' bounds as ``rho``, ``b = B / R`` and ``f = Delta lambda / lambda``."""
    rho = _pair(section, "reference_ratio", lambda s, k: s.number(k, minimum=0.0, strict=True,
                                                                  maximum=0.9))  # fmt: skip
    baseline = _pair(section, "baseline", lambda s, k: s.length(k, minimum=0.0))
    widest = get_band(conditions.star.band).fractional_width * conditions.wavelength
    bandwidth = _pair(section, "bandwidth", lambda s, k: s.length(k, minimum=0.0,
                                                                  maximum=widest))  # fmt: skip
    if not bandwidth[0] > 0:  # no light in a zero band: the noise law needs photons
        raise section.error("bandwidth", "the lower bound must be > 0 m")
    section.reject_unknown()
    radius = conditions.radius
    if baseline[1] / radius <= (3 + rho[0]) * (1 + margin):
        raise section.error(
            "baseline",
            f"the upper bound must exceed (3R + r)(1 + margin) = "
            f"{(3 * radius + rho[0] * radius) * (1 + margin):.4g} m at the lowest r/R",
        )
    wavelength = conditions.wavelength
    return Bounds(rho, tuple(v / radius for v in baseline),
                  tuple(v / wavelength for v in bandwidth), margin)  # fmt: skip


def _sweep(section: Section) -> Sweep:
    default = Sweep()
    lists = {}
    for key, field, minimum in (("reference_ratios", "rhos", 0.0), ("baseline_ratios", "bs", 3.0),
                                ("bandwidth_fractions", "fractions", 0.0),
                                ("photons", "photons", 0.0)):  # fmt: skip
        value = section.raw(key, list(getattr(default, field)))
        if not isinstance(value, list) or len(value) < 2:
            raise section.error(key, "expected a list of at least 2 numbers")
        lists[field] = tuple(section.with_value(key, v).number(key, minimum=minimum, strict=True)
                             for v in value)  # fmt: skip
    seeds = section.integer("seeds", default.seeds, minimum=1, maximum=100)
    section.reject_unknown()
    return Sweep(**lists, seeds=seeds)
