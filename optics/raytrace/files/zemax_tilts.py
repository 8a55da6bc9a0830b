"""Coordinate breaks of a ``.zmx`` file: ``COORDBRK`` surfaces and a surface's own tilt and
decenter (``SCBD``), both as :class:`CoordinateBreak` elements.

``SCBD a order after dx dy tx ty tz``, as OpticStudio writes it (the layout read by the
ZemaxUtils project's ``.zmx`` editor, the one public reader of it found, and seen on real files
where a 90 degree tilt about x turns the image plane of an off-axis paraboloid square to its
chief ray): ``a`` is 1 (no other value seen: another is refused), ``order`` 0 decenters and
then tilts about x, y, z, 1 tilts z, y, x and then decenters, as a ``COORDBRK``'s ``PARM 6``;
``dx dy`` are in lens units and ``tx ty tz`` in degrees, applied before the surface.  ``after``
says what follows the surface: 0 (explicit) keeps the tilted axis, the explicit after-surface
values being zero (a record of non-zero ones is not read, and refused as unknown), 2 (reverse
this surface) undoes the tilt and decenter, so that the thickness runs along the axis before
them.  The other modes (pickups) are refused.
"""

from __future__ import annotations

import math

from tiwfs.optics.raytrace.files.zemax_records import Block, Reader
from tiwfs.optics.raytrace.placement import Placement, euler_xyz
from tiwfs.optics.raytrace.system import CoordinateBreak

AFTER_MODES = {0: "explicit", 2: "reverse this surface"}
"""The ``SCBD`` after-surface modes read (1 pickup this surface, 3.. pickups of another surface
are refused)."""


def coordinate_break(parms, thickness, scale, name) -> CoordinateBreak:
    """PARM 1, 2 decenter x, y; 3, 4, 5 tilts about x, y, z (degrees); 6 the order flag.

    Order 0 is decenter, then tilt x, y, z, as :class:`CoordinateBreak`.  Order 1 tilts z,
    y, x first and then decenters along the tilted axes (the exact inverse of an order-0
    break with the parameters negated); it is converted to the order-0 break that lands on the
    same frame.
    """
    decenter = (parms.get(1, 0.0) * scale, parms.get(2, 0.0) * scale, 0.0)
    tilts = tuple(math.radians(parms.get(i, 0.0)) for i in (3, 4, 5))
    if parms.get(6, 0.0) == 0.0:
        return CoordinateBreak(decenter, tilts, thickness, name)
    frame = Placement()
    for axis in (2, 1, 0):
        frame = frame.rotated(tuple(tilts[i] if i == axis else 0.0 for i in range(3)))
    frame = frame.moved(decenter)
    origin = tuple(float(v) for v in frame.origin)
    return CoordinateBreak(origin, euler_xyz(frame.matrix), thickness, name)


def surface_tilt(
    reader: Reader, block: Block, scale: float
) -> tuple[CoordinateBreak | None, CoordinateBreak | None]:
    """The breaks before and after a surface that its ``SCBD`` record asks for.

    Returns ``(None, None)`` without the record or with all of its values zero; the break after
    is ``None`` in the explicit mode (the surface's thickness then runs along the tilted axis)
    and the exact inverse of the break before in the reverse mode; both have zero thickness.
    """
    line = block.get("SCBD")
    if line is None:
        return None, None
    k = block.number
    if len(line.fields) != 8:
        raise reader.error(line, f"SCBD has {len(line.fields)} numbers, expected 8", k)
    flag, order, after = (reader.integer(line, i, k) for i in range(3))
    if flag != 1:
        raise reader.error(line, f"SCBD first number {flag} is not read (only 1)", k)
    if order not in (0, 1):
        raise reader.error(line, f"SCBD order {order} is not 0 or 1", k)
    if after not in AFTER_MODES:
        raise reader.error(
            line,
            f"SCBD after-surface mode {after} (a pickup) is not supported "
            "(supported: 0 explicit, 2 reverse this surface)",
            k,
        )
    values = [reader.number(line, i, k) for i in range(3, 8)]
    if not any(values):
        return None, None
    parms = {i + 1: value for i, value in enumerate(values)}
    before = coordinate_break({**parms, 6: order}, 0.0, scale, f"SCBD of surface {k}")
    if after == 0:
        return before, None
    reverse = {i: -value for i, value in parms.items()}
    return before, coordinate_break({**reverse, 6: 1 - order}, 0.0, scale, f"SCBD after {k}")
