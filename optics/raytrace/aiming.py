"""Ray aiming: a field's beam centred on the real chief ray through the stop's centre, for the
files that ask OpticStudio for ray aiming (``RAIM``).

Without aiming the chief ray of a field starts at the paraxial entrance pupil's centre.  A
wide-angle lens images its stop with large pupil aberrations: its real chief ray at a large
field then misses the stop's centre by much, and may not get through the lens at all.  With
``OpticalSystem.ray_aiming`` the chief ray's start on the entrance-pupil plane is moved until the
real ray crosses the stop's centre (Newton's method on the ray traced up to the stop, the
Jacobian by finite differences; from the field's smaller angles first when the paraxial start
does not get through), and every ray of the field is moved by the same shift.

This is the pupil's shift only: the beam keeps the paraxial pupil's shape, where OpticStudio
aims each ray at its own point of the stop (the pupil's distortion and compression too).  On
axis nothing moves, so on-axis results equal the unaimed ones, and differ from OpticStudio's
where the pupil has spherical aberration (the ``.zmx`` reader warns: ``aiming_note``).
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from tiwfs.optics.raytrace.object_space import incoming_rays
from tiwfs.optics.raytrace.system import FAILURE_NAMES, OpticalSystem, Surface

NEWTON_STEPS = 30
"""Most Newton steps for one field angle (each traces the chief ray to the stop 3 times)."""

TOLERANCE = 1e-12
"""Largest miss of the stop's centre, relative to the entrance-pupil diameter."""

CONTINUATION_STEPS = (1, 4, 16, 64)
"""Numbers of field-angle steps tried from the axis when a direct solve does not get through."""


def aim(system: OpticalSystem, x, y, field, wavelength) -> tuple[np.ndarray, np.ndarray]:
    """Entrance-pupil-plane starts ``(x, y)`` moved by the field's chief-ray shift.

    Raises
    ------
    ValueError
        When no chief ray of the field crosses the stop's centre (the message says why).
    """
    wavelength = system.resolve_wavelength(wavelength)
    cache = system.__dict__.setdefault("_aimed", {})
    key = (tuple(field), wavelength)
    if key not in cache:
        cache[key] = _chief_shift(system, tuple(field), wavelength)
    shift_x, shift_y = cache[key]
    return x + shift_x, y + shift_y


def _chief_shift(system: OpticalSystem, field, wavelength) -> tuple[float, float]:
    """Start of the real chief ray through the stop's centre, on the entrance-pupil plane."""
    to_stop = _up_to_stop(system)
    if to_stop is None or not any(field):  # the stop is the entrance pupil, or on axis
        return 0.0, 0.0
    why = ""
    for steps in CONTINUATION_STEPS:
        start = np.zeros(2)
        for fraction in np.linspace(0.0, 1.0, steps + 1)[1:]:
            angles = (field[0] * fraction, field[1] * fraction)
            start, why = _newton(system, to_stop, angles, wavelength, start)
            if why:
                break
        if not why:
            return float(start[0]), float(start[1])
    raise ValueError(f"ray aiming: no chief ray of field {field} rad crosses the stop ({why})")


def stop_height(system: OpticalSystem, y: float, wavelength=None) -> float:
    """Height at the stop of the on-axis real ray through entrance-pupil height ``y``."""
    to_stop = _up_to_stop(system)
    if to_stop is None:
        return y
    position, direction, opl = incoming_rays(system, np.zeros(1), np.array([y]), (0, 0), wavelength)
    rays = to_stop.trace(position, direction, wavelength, opl=opl)
    if not rays.valid[0]:
        raise ValueError(f"the on-axis ray at pupil height {y} m does not reach the stop")
    return float(rays.position[1][0])


def aim_at(system: OpticalSystem, goal, field, wavelength, start) -> np.ndarray:
    """The entrance-pupil-plane start of the real ray of ``field`` that crosses the stop at
    ``goal`` (its own frame, metres), from ``start``.

    Raises
    ------
    ValueError
        When no such ray is found (the message says why).
    """
    to_stop = _up_to_stop(system)
    if to_stop is None:
        return np.array(goal, dtype=float)
    found, why = _newton(system, to_stop, field, wavelength, start, goal)
    if why:
        raise ValueError(
            f"ray aiming: no ray of field {field} rad crosses the stop at {goal} m ({why})"
        )
    return found


def _newton(system, to_stop, field, wavelength, start, goal=(0.0, 0.0)) -> tuple[np.ndarray, str]:
    """The start whose ray crosses the stop at ``goal`` (default its centre), from ``start``;
    and why it failed ('')."""
    step = 1e-6 * system.entrance_pupil_diameter
    tolerance = TOLERANCE * system.entrance_pupil_diameter
    here = np.array(start, dtype=float)

    def on_stop(point):
        probes = np.array([point, point + (step, 0.0), point + (0.0, step)])
        position, direction, opl = incoming_rays(
            system, probes[:, 0], probes[:, 1], field, wavelength
        )
        rays = to_stop.trace(position, direction, wavelength, opl=opl)
        if not rays.valid.all():
            failed = int(np.flatnonzero(~rays.valid)[0])
            return None, FAILURE_NAMES[int(rays.failure[failed])]
        return np.array([rays.position[0], rays.position[1]]), ""

    for _ in range(NEWTON_STEPS):
        landing, why = on_stop(here)
        if landing is None:
            return here, why
        miss = landing[:, 0] - np.asarray(goal)
        if np.abs(miss).max() <= tolerance:
            return here, ""
        jacobian = (landing[:, 1:] - landing[:, :1]) / step
        here = here - np.linalg.lstsq(jacobian, miss, rcond=None)[0]
    return here, "no convergence"


def _up_to_stop(system: OpticalSystem) -> OpticalSystem | None:
    """The system cut after its stop (the stop its last surface), with no clear apertures (an
    obscured stop or a baffle must not stop the chief ray aiming looks for), or None if the
    stop is the first surface."""
    if system.stop_index == 0:
        return None
    stop = system.surfaces[system.stop_index]
    end = next(i for i, e in enumerate(system.elements) if isinstance(e, Surface) and e is stop)
    elements = system.elements[: end + 1]
    return OpticalSystem(
        tuple(replace(e, aperture=None) if isinstance(e, Surface) else e for e in elements),
        system.entrance_pupil_diameter,
        system.wavelengths,
        system.field_angles,
        object_distance=system.object_distance,
    )
