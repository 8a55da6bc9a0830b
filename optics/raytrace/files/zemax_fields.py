"""The fields of a ``.zmx`` file (``FTYP``, ``XFLN``, ``YFLN``) as the object-space angles
an :class:`~.system.OpticalSystem` takes.

``FTYP`` type 0 gives angles (degrees), 1 object heights, 2 paraxial image heights and 3
real image heights (lens units).  Each becomes the angle of the field's chief ray through the
paraxial entrance pupil's centre (docs/raytrace.md, section 9b):

* object height ``h`` (finite object): ``tan theta = -h / (d + z_pupil)``, the object point at
  height ``h`` (:func:`~.launch.object_point`);
* paraxial image height ``h'``: ``tan theta = h' / H``, ``H`` the paraxial chief ray's image
  height per unit slope (:attr:`~.paraxial.FirstOrder.chief_image_height`);
* real image height: the angle whose real chief ray lands at ``h'`` on the image surface, by
  Newton's method from the paraxial angle.

Type 4 (theodolite angles) and any other is refused.
"""

from __future__ import annotations

import math

import numpy as np

from tiwfs.optics.raytrace.files.zemax_header import ftyp_count
from tiwfs.optics.raytrace.files.zemax_records import Block, Reader
from tiwfs.optics.raytrace.launch import chief_ray
from tiwfs.optics.raytrace.paraxial import first_order
from tiwfs.optics.raytrace.system import FAILURE_NAMES, OpticalSystem

FIELD_TYPES = {0: "angle", 1: "object height", 2: "paraxial image height", 3: "real image height"}

NEWTON_STEPS = 30
"""Most Newton steps of the real-image-height solve (it converges in a handful)."""


def field_values(reader: Reader, header: Block) -> tuple[int, list[tuple[float, float]]]:
    """The field type and the XFLN / YFLN values as the file gives them (lens units or degrees).

    The count is FTYP's third number, else up to the last non-zero entry.
    """
    ftyp = header.get("FTYP")
    kind = reader.integer(ftyp, 0) if ftyp else 0
    if kind not in FIELD_TYPES:
        supported = ", ".join(f"{k} {name}" for k, name in FIELD_TYPES.items())
        raise reader.error(ftyp, f"field type {kind} is not supported (supported: {supported})")
    columns = []
    for key in ("XFLN", "YFLN"):
        line = header.get(key)
        columns.append([reader.number(line, i) for i in range(len(line.fields))] if line else [])
    count = ftyp_count(reader, header, 3)
    if not count:
        used = [i for c in columns for i, v in enumerate(c) if v != 0.0]
        count = max(used, default=0) + 1
    values = [tuple(c[i] if i < len(c) else 0.0 for c in columns) for i in range(count)]
    return kind, values


def field_angles(
    reader: Reader, header: Block, system: OpticalSystem, scale: float
) -> tuple[tuple[float, float], ...]:
    """The fields as angles ``(x, y)`` in radians, for ``system`` (its final pupil)."""
    kind, values = field_values(reader, header)
    line = header.get("FTYP")
    if kind == 0:
        for i, (x, y) in enumerate(values):
            if max(abs(x), abs(y)) >= 90.0:
                raise reader.error(header.get("YFLN"), f"field {i + 1} is not below 90 degrees")
        return tuple((math.radians(x), math.radians(y)) for x, y in values)
    data = first_order(system)
    heights = [(x * scale, y * scale) for x, y in values]
    if kind == 1:
        if math.isinf(system.object_distance):
            raise reader.error(line, "object-height fields need a finite object distance")
        reach = system.object_distance + data.entrance_pupil_position
        return tuple((math.atan(-x / reach), math.atan(-y / reach)) for x, y in heights)
    if data.afocal or data.chief_image_height == 0:
        raise reader.error(line, f"{FIELD_TYPES[kind]} fields need an image (not afocal)")
    paraxial = [
        (math.atan(x / data.chief_image_height), math.atan(y / data.chief_image_height))
        for x, y in heights
    ]
    if kind == 2:
        return tuple(paraxial)
    return tuple(
        _real_height_angle(reader, line, system, target, start, i + 1)
        for i, (target, start) in enumerate(zip(heights, paraxial, strict=True))
    )


def _landing(system: OpticalSystem, angles) -> np.ndarray | None:
    """Where the real chief ray of field ``angles`` meets the image surface; None if it fails."""
    ray = chief_ray(system, (float(angles[0]), float(angles[1])), system.wavelengths[0])
    if not ray.valid[0]:
        return None
    return np.array([ray.position[0][0], ray.position[1][0]])


def _real_height_angle(reader, line, system, target, start, number) -> tuple[float, float]:
    """Newton's method on the chief ray's landing point, from the paraxial angles ``start``."""
    goal = np.array(target)
    angles = np.array(start, dtype=float)
    tolerance = 1e-12 * max(np.abs(goal).max(), 1e-3)  # metres
    step = 1e-7
    for _ in range(NEWTON_STEPS):
        here = _landing(system, angles)
        if here is None:
            break
        miss = here - goal
        if np.abs(miss).max() <= tolerance:
            return float(angles[0]), float(angles[1])
        jacobian = np.empty((2, 2))
        for axis in range(2):
            moved = angles.copy()
            moved[axis] += step
            there = _landing(system, moved)
            if there is None:
                break
            jacobian[:, axis] = (there - here) / step
        else:
            # A field along one axis leaves the other's derivative singular only if that
            # axis has no power; the least-squares step handles it.
            angles = angles - np.linalg.lstsq(jacobian, miss, rcond=None)[0]
            continue
        break
    ray = chief_ray(system, (float(angles[0]), float(angles[1])), system.wavelengths[0])
    why = FAILURE_NAMES[int(ray.failure[0])] if not ray.valid[0] else "no convergence"
    raise reader.error(
        line,
        f"field {number}: no real chief ray lands at image height {tuple(target)} m ({why})",
    )
