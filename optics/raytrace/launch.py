"""Rays launched from the object through entrance-pupil points and traced: the rays of
:mod:`~tiwfs.optics.raytrace.object_space`, aimed at the stop when the system asks for it
(:mod:`~tiwfs.optics.raytrace.aiming`); :mod:`~tiwfs.optics.raytrace.wavefront` builds the OPD
on them."""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

import numpy as np

from tiwfs.optics.raytrace.aiming import aim
from tiwfs.optics.raytrace.namespace import NUMPY, ArrayNamespace
from tiwfs.optics.raytrace.object_space import incoming_rays
from tiwfs.optics.raytrace.object_space import object_point as object_point  # re-exported
from tiwfs.optics.raytrace.paraxial import first_order
from tiwfs.optics.raytrace.system import OpticalSystem, TraceResult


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
        Points on the paraxial entrance-pupil plane, metres (any shape).  With
        ``system.ray_aiming``, moved by the field's shift that puts its chief ray through the
        stop's centre (:mod:`~tiwfs.optics.raytrace.aiming`).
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
    if system.ray_aiming:
        x, y = aim(system, x, y, field, wavelength)
    position, direction, opl = incoming_rays(system, x, y, field, wavelength)
    target = system if apertures else _without_apertures(system)
    return target.trace(position, direction, wavelength, opl=opl, record=record)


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
    if not math.isinf(system.object_distance) or system.ray_aiming:
        raise ValueError(
            "trace_chief launches a collimated beam without ray aiming: the object must be at "
            "infinity and ray_aiming off"
        )
    z_pupil = first_order(system, wavelength).entrance_pupil_position
    opl = at[0] * direction[0] + at[1] * direction[1] + z_pupil * direction[2]
    start = (at[0], at[1], z_pupil)
    return _without_apertures(system).trace(start, tuple(direction[:3]), wavelength, opl=opl, ns=ns)
