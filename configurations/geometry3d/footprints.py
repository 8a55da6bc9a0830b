"""Where a traced beam meets each surface: footprints, outlines cut round them, and holes.

A ring of :data:`RING_RAYS` rim rays is traced through a system once; its hits size the
elements that have no clear aperture (a mirror cut to the beam's footprint, a lens as wide
as its beam) and the straight pieces between surfaces say where a mirror must be pierced
for a beam to pass (the perforation of a Cassegrain primary).
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from tiwfs.configurations.geometry3d.solids import ellipse, rectangle
from tiwfs.optics.raytrace.launch import launch
from tiwfs.optics.raytrace.object_space import field_direction
from tiwfs.optics.raytrace.placement import Placement
from tiwfs.optics.raytrace.surfaces import CircularAperture, RectangularAperture
from tiwfs.optics.raytrace.system import OpticalSystem, Surface

RING_RAYS = 48
"""Rim rays traced to find the beam footprint on each surface."""

FOOTPRINT_MARGIN = 1.05
"""Footprint-sized outlines and holes are this much larger than the beam: a mechanical rim."""

Segments = Sequence[tuple[np.ndarray, np.ndarray]]
"""Straight pieces of a traced beam: pairs of ``(3, N)`` global start and end points."""

Outline = tuple[np.ndarray, np.ndarray | None, tuple[float, float]]
"""Outer outline, hole outline (or None) and centre of an element, in local ``(x, y)``."""


def ring_beam(
    system: OpticalSystem, center: tuple[float, float], radius: float
) -> tuple[list[np.ndarray], list[np.ndarray]]:
    """Global ``(3, N)`` hits of the rim rays on each surface, and which rays reached it."""
    angles = np.linspace(0.0, 2 * np.pi, RING_RAYS, endpoint=False)
    result = launch(
        system,
        center[0] + radius * np.cos(angles),
        center[1] + radius * np.sin(angles),
        record=True,
    )
    points = [np.asarray(p, dtype=float) for p in result.path]
    # A ray that failed at a later surface did meet this one; one that missed it did not.
    reached = [(result.failed_at == -1) | (result.failed_at > k) for k in range(len(points))]
    return points, reached


def pieces(points: list[np.ndarray], reached: list[np.ndarray]) -> Segments:
    """:func:`beam_segments` from the hits and reach flags of :func:`ring_beam`."""
    return [
        (points[k][:, reached[k + 1]], points[k + 1][:, reached[k + 1]])
        for k in range(len(points) - 1)
    ]


def beam_segments(
    system: OpticalSystem, pupil_center: tuple[float, float], pupil_radius: float
) -> Segments:
    """Straight pieces of the rim beam between consecutive surfaces, in global coordinates.

    Piece ``k`` runs from surface ``k`` to surface ``k + 1``, for the rays that reach the
    latter.
    """
    return pieces(*ring_beam(system, pupil_center, pupil_radius))


def to_local(frame: Placement, points: np.ndarray) -> np.ndarray:
    """Global ``(3, N)`` points in a surface's local frame."""
    return np.asarray(frame.inverse().to_global(tuple(points)), dtype=float).reshape(3, -1)


def reach(hits: np.ndarray, index: int, surface: Surface) -> float:
    """Largest distance of the beam's local hits from the surface's axis, metres.

    Raises
    ------
    ValueError
        If no ray reaches the surface (it needs a clear aperture to be drawn).
    """
    if hits.shape[1] == 0:
        raise ValueError(
            f"no ray of the beam reaches surface {index} ({surface.name or 'unnamed'}): "
            f"give it a clear aperture to be drawn"
        )
    return float(np.max(np.hypot(hits[0], hits[1])))


def extent(surface: Surface, hits: np.ndarray, index: int, floor: float) -> float:
    """Outer radius of a lens surface: its aperture's, else the beam's with a margin."""
    if surface.aperture is not None:
        return surface.aperture.extent
    return max(FOOTPRINT_MARGIN * reach(hits, index, surface), floor)


def mirror_outline(
    surface: Surface,
    frame: Placement,
    hits: np.ndarray,
    through: Segments,
    floor: float,
    segments: int,
    index: int,
) -> Outline:
    """A mirror's outline: its clear aperture's, else the footprint's with a hole where the
    pieces ``through`` pierce it (an ellipse round the footprint's bounding box)."""
    aperture = surface.aperture
    if isinstance(aperture, CircularAperture):
        inner = None
        if aperture.inner_radius > 0:
            inner = ellipse(aperture.center, aperture.inner_radius, aperture.inner_radius, segments)
        outer = ellipse(aperture.center, aperture.semi_diameter, aperture.semi_diameter, segments)
        return outer, inner, aperture.center
    if isinstance(aperture, RectangularAperture):
        return (
            rectangle(aperture.center, aperture.half_x, aperture.half_y, segments),
            None,
            (aperture.center),
        )
    reach(hits, index, surface)
    low, high = hits[:2].min(axis=1), hits[:2].max(axis=1)
    center = (float(low[0] + high[0]) / 2, float(low[1] + high[1]) / 2)
    half_x, half_y = (float(h) for h in np.maximum(FOOTPRINT_MARGIN * (high - low) / 2, floor))
    hole = hole_radius(frame, center, (half_x, half_y), through)
    inner = None if hole == 0 else ellipse(center, hole, hole, segments)
    return ellipse(center, half_x, half_y, segments), inner, center


def hole_radius(
    frame: Placement,
    center: tuple[float, float],
    half: tuple[float, float],
    through: Segments,
) -> float:
    """Radius round ``center`` of the hole the beam pieces ``through`` need, 0 for none.

    A piece crossing the mirror's vertex plane inside its outline pierces it.  A hole that
    would leave no rim is not cut: that beam crosses the element whole, a design conflict
    the picture should show.
    """
    distances = []
    for start, end in through:
        a, b = to_local(frame, start), to_local(frame, end)
        # Strict sign change: a piece that starts or ends on the mirror only touches it.
        crosses = a[2] * b[2] < 0
        if not crosses.any():
            continue
        a, b = a[:, crosses], b[:, crosses]
        point = a + a[2] / (a[2] - b[2]) * (b - a)
        dx, dy = point[0] - center[0], point[1] - center[1]
        inside = (dx / half[0]) ** 2 + (dy / half[1]) ** 2 < 1.0
        distances.extend(np.hypot(dx, dy)[inside])
    if not distances:
        return 0.0
    radius = FOOTPRINT_MARGIN * max(distances)
    return radius if radius < 0.8 * min(half) else 0.0


def substrate_side(frame: Placement, points: list[np.ndarray], index: int) -> float:
    """+1 or -1: the local ``z`` side of surface ``index`` the incoming beam travels towards."""
    if index > 0:
        before = points[index - 1]
    else:
        before = points[0] - np.array(field_direction((0.0, 0.0)))[:, None]
    travel = to_local(frame, points[index])[2] - to_local(frame, before)[2]
    return 1.0 if np.mean(travel) >= 0 else -1.0
