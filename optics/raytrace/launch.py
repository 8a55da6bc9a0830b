"""Rays launched from the object: a collimated beam from an object at infinity, or the
spherical wave from a finite object's point, through points of the paraxial entrance pupil
(:mod:`~tiwfs.optics.raytrace.wavefront` builds the OPD on them).

Rays from an object at infinity at field angle ``(theta_x, theta_y)`` travel along
``(tan theta_x, tan theta_y, 1) / norm`` and start with the optical path that puts them on one
incoming plane wavefront.  A finite object (``system.object_distance``) sends a spherical
wave from the field's object point (:func:`object_point`), optical path 0 at the point.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

import numpy as np

from tiwfs.optics.raytrace.namespace import NUMPY, ArrayNamespace
from tiwfs.optics.raytrace.paraxial import first_order, paraxial_data
from tiwfs.optics.raytrace.system import OpticalSystem, TraceResult


def field_direction(field: tuple[float, float]) -> tuple[float, float, float]:
    """Unit direction of the collimated beam from field angles ``(x, y)`` in radians."""
    tx, ty = math.tan(field[0]), math.tan(field[1])
    norm = math.sqrt(tx * tx + ty * ty + 1.0)
    return tx / norm, ty / norm, 1.0 / norm


def launch(
    system: OpticalSystem,
    x: np.ndarray,
    y: np.ndarray,
    field: tuple[float, float] = (0.0, 0.0),
    wavelength: float | None = None,
    *,
    apertures: bool = True,
    record: bool = False,
) -> TraceResult:
    """Trace collimated rays through the entrance-pupil points ``(x, y)`` (metres).

    Parameters
    ----------
    system : OpticalSystem
    x, y : array_like
        Points on the paraxial entrance-pupil plane, metres (any shape).
    field : tuple of float
        Field angles ``(x, y)`` in radians.
    wavelength : float, optional
        Metres; default the system's primary wavelength.
    apertures : bool
        Flag vignetted rays (False: trace through every aperture, for the chief ray of an
        obscured telescope).
    record : bool
        Keep the global intersection points (for layout plots).
    """
    x, y = np.broadcast_arrays(np.asarray(x, dtype=float), np.asarray(y, dtype=float))
    z_pupil = paraxial_data(system, wavelength).entrance_pupil_position
    z = np.full(x.shape, z_pupil)
    if math.isinf(system.object_distance):
        dx, dy, dz = field_direction(field)
        # Optical path from the plane wavefront through the origin, perpendicular to the beam.
        opl = x * dx + y * dy + z * dz
        direction = (np.full(x.shape, dx), np.full(x.shape, dy), np.full(x.shape, dz))
    else:
        direction, opl = _from_object_point(system, x, y, field, z_pupil)
    target = system if apertures else _without_apertures(system)
    return target.trace((x, y, z), direction, wavelength, opl=opl, record=record)


def object_point(system: OpticalSystem, field: tuple[float, float], z_pupil: float) -> tuple:
    """``(x, y, z)`` of a finite object's point of field angles ``field``: where the ray at
    those angles through the entrance pupil's centre (``z_pupil``) leaves the object plane."""
    reach = system.object_distance + z_pupil
    return (-reach * math.tan(field[0]), -reach * math.tan(field[1]), -system.object_distance)


def _from_object_point(system, x, y, field, z_pupil) -> tuple:
    """Directions and starting optical paths, on the entrance-pupil plane, of the rays from a
    finite object's point: the spherical wave from it, optical path 0 at the point (a virtual
    object, beyond the pupil, has the wave converge on it)."""
    px, py, pz = object_point(system, field, z_pupil)
    vx, vy, vz = x - px, y - py, np.full(x.shape, z_pupil - pz)
    length = np.sqrt(vx * vx + vy * vy + vz * vz)
    sign = 1.0 if z_pupil > pz else -1.0
    return (sign * vx / length, sign * vy / length, sign * vz / length), sign * length


def chief_ray(
    system: OpticalSystem,
    field: tuple[float, float],
    wavelength: float,
    at: tuple[float, float] = (0.0, 0.0),
) -> TraceResult:
    """The one chief ray of ``field`` through entrance-pupil point ``at`` (metres).

    Every clear aperture is ignored: an obscured telescope blocks its own chief ray, which
    still defines the reference sphere and the spot diagram's origin.
    """
    return launch(system, np.full(1, at[0]), np.full(1, at[1]), field, wavelength, apertures=False)


def _without_apertures(system: OpticalSystem) -> OpticalSystem:
    """The same system with every clear aperture removed."""
    result = system
    for index, surface in enumerate(system.surfaces):
        if surface.aperture is not None:
            result = result.replace_surface(index, aperture=None)
    return result


def trace_chief(
    system: OpticalSystem,
    direction: Sequence,
    wavelength: Any,
    at: tuple[Any, Any],
    ns: ArrayNamespace = NUMPY,
) -> TraceResult:
    """The chief ray along ``direction`` through entrance-pupil point ``at``, for numbers
    (``ns`` NUMPY) or casadi symbols alike.

    Every clear aperture is ignored, as in :func:`chief_ray`; the ray starts on the paraxial
    entrance-pupil plane with the optical path of the incoming plane wavefront through the
    origin.
    """
    if not math.isinf(system.object_distance):
        raise ValueError("trace_chief launches a collimated beam: the object must be at infinity")
    z_pupil = first_order(system, wavelength).entrance_pupil_position
    opl = at[0] * direction[0] + at[1] * direction[1] + z_pupil * direction[2]
    start = (at[0], at[1], z_pupil)
    return _without_apertures(system).trace(start, tuple(direction[:3]), wavelength, opl=opl, ns=ns)
