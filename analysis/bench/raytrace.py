"""Ray-trace throughput on the Hubble prescription, and the same trace in Optiland if installed.

Optiland is not a dependency: when it is importable the same prescription is built in it and
traced with the same rays in the same run, and the ratio is reported.
"""

from __future__ import annotations

import warnings
from importlib.resources import files

import numpy as np

from tiwfs.analysis.bench.timing import call_seconds
from tiwfs.optics.raytrace.files.prescription import load_prescription
from tiwfs.optics.raytrace.launch import launch
from tiwfs.optics.raytrace.system import OpticalSystem

HUBBLE = files("tiwfs.optics.raytrace") / "examples" / "hubble.toml"


def pupil_points(system: OpticalSystem, count: int, seed: int = 0) -> np.ndarray:
    """``count`` random points inside the entrance pupil, metres (seeded)."""
    rng = np.random.default_rng(seed)
    radius = system.entrance_pupil_diameter / 2
    r = radius * np.sqrt(rng.uniform(0, 1, count))
    angle = rng.uniform(0, 2 * np.pi, count)
    return np.stack([r * np.cos(angle), r * np.sin(angle)])


def _best_seconds(function, repeats: int) -> float:
    """Fastest of ``repeats`` timed calls after one warm-up (least disturbed by other load)."""
    return min(call_seconds(function, repeats, warmup=1))


def optiland_tracer(system: OpticalSystem, points: np.ndarray):
    """A callable tracing the pupil ``points`` (metres) through ``system`` rebuilt in
    Optiland (mirrors and conics only, on axis), or ``None`` when Optiland is not installed."""
    try:
        from optiland.optic import Optic
    except ImportError:
        return None
    mm = 1e3
    lens = Optic()
    lens.add_surface(index=0, radius=np.inf, thickness=np.inf)
    for index, surface in enumerate(system.surfaces[:-1], start=1):
        lens.add_surface(
            index=index,
            radius=surface.shape.radius * mm,
            conic=surface.shape.conic,
            thickness=surface.thickness * mm,
            material="mirror",
            is_stop=surface.stop,
        )
    lens.add_surface(index=len(system.surfaces))
    lens.set_aperture(aperture_type="EPD", value=system.entrance_pupil_diameter * mm)
    lens.set_field_type(field_type="angle")
    lens.add_field(y=0)
    lens.add_wavelength(value=system.wavelengths[0] * 1e6, is_primary=True)
    normalised = points / (system.entrance_pupil_diameter / 2)
    wavelength_um = system.wavelengths[0] * 1e6

    def trace():
        with warnings.catch_warnings():
            # Its numba kernels print compiler diagnostics on the first call.
            warnings.simplefilter("ignore")
            return lens.trace_generic(0.0, 0.0, normalised[0], normalised[1], wavelength_um)

    return trace


def _optiland_seconds(system: OpticalSystem, points: np.ndarray, repeats: int) -> float | None:
    """Time Optiland tracing the same Hubble rays, or ``None`` when it is not installed."""
    tracer = optiland_tracer(system, points)
    return None if tracer is None else _best_seconds(tracer, repeats)


def raytrace_bench(rays: int = 1_000_000, repeats: int = 5, compare: bool = True) -> dict:
    """Ray-surface intersections per second through the Hubble prescription.

    Returns
    -------
    dict
        ``rays``, ``surfaces`` (traced per ray: M1, M2, image), ``seconds`` (best of
        ``repeats``), ``intersections_per_second`` and, when Optiland is installed,
        ``optiland_seconds`` and ``speed_ratio`` (Optiland time / tiwfs time); ``compare``
        False skips that.
    """
    if rays < 1 or repeats < 1:
        raise ValueError(f"rays and repeats must be >= 1, got {rays} and {repeats}")
    system = load_prescription(HUBBLE)
    points = pupil_points(system, rays)
    seconds = _best_seconds(lambda: launch(system, points[0], points[1]), repeats)
    surfaces = len(system.surfaces)
    report = {
        "rays": rays,
        "surfaces": surfaces,
        "seconds": seconds,
        "intersections_per_second": rays * surfaces / seconds,
    }
    other = _optiland_seconds(system, points, repeats) if compare else None
    if other is not None:
        report["optiland_seconds"] = other
        report["speed_ratio"] = other / seconds
    return report
