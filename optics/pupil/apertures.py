"""Pupil apertures: circles, central obscurations, spiders and hexagonal segmented mirrors.

Every aperture answers ``inside(x, y)`` for pixel-centre coordinates in metres (the origin
is the aperture centre unless a ``center`` is given), so the same description serves the
simulation (which samples it) and the retrieval (which knows it as geometry).  Grey,
anti-aliased edges come from :func:`transmission`, which averages ``inside`` over
sub-pixel positions.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Protocol

import numpy as np
from scipy import ndimage
from scipy.optimize import brentq

from tiwfs.optics.pupil.sampling import require_positive

# Face normals of a flat-topped hexagon (vertices on the +x axis): its flats face these angles,
# which are also the directions of its six neighbours on a hexagonal lattice.
_HEX_NORMAL_ANGLES = np.deg2rad([30.0, 90.0, 150.0])


class Aperture(Protocol):
    """Anything that tells which pupil points transmit."""

    def inside(self, x: np.ndarray, y: np.ndarray) -> np.ndarray:
        """Boolean array, True where the point ``(x, y)`` (metres) transmits."""
        ...  # pragma: no cover - protocol


#: Relative distance within which a point counts as lying on an edge.  Pixel centres often
#: lie exactly on an edge (a radius of a whole number of pixels), and the same pupil pixel
#: computed two ways (set, or as lambda F / (n p)) differs by rounding: without the margin
#: such pixels flip between the simulated frame and the retriever's support (measured: 12
#: edge pixels of a 20-pixel radius, which cost the deconvolution a factor 50 in accuracy).
EDGE_TOLERANCE = 1e-12


def circle(x: np.ndarray, y: np.ndarray, radius: float, center=(0.0, 0.0)) -> np.ndarray:
    """True strictly inside the disk of ``radius`` metres centred on ``center = (x0, y0)``.

    A point on the rim (to :data:`EDGE_TOLERANCE`) is outside: a pixel centred on a circle has
    less than half its area inside it, so it leaves a pupil and stays clear of an obscuration.
    Counting it in would leave a lone pixel at each cardinal point of a whole-pixel radius.
    """
    require_positive(radius=radius)
    return (x - center[0]) ** 2 + (y - center[1]) ** 2 < radius**2 * (1 - 2 * EDGE_TOLERANCE)


def spider_clear(
    x: np.ndarray, y: np.ndarray, vanes: int, width: float, angle: float = 0.0
) -> np.ndarray:
    """True where none of ``vanes`` radial vanes of full ``width`` (m) blocks the point.

    Vane ``k`` starts at the origin and runs outwards at ``angle + 2 pi k / vanes`` radians.
    """
    clear = np.ones(np.broadcast_shapes(np.shape(x), np.shape(y)), dtype=bool)
    for k in range(vanes):
        phi = angle + 2 * math.pi * k / vanes
        along = x * math.cos(phi) + y * math.sin(phi)
        across = -x * math.sin(phi) + y * math.cos(phi)
        clear &= ~((along >= 0) & (np.abs(across) <= width / 2 * (1 - EDGE_TOLERANCE)))
    return clear


def hexagon(
    x: np.ndarray, y: np.ndarray, flat_to_flat: float, center=(0.0, 0.0), rotation: float = 0.0
) -> np.ndarray:
    """True inside a flat-topped regular hexagon (vertices on the x axis before ``rotation``)."""
    inside = np.ones(np.broadcast_shapes(np.shape(x), np.shape(y)), dtype=bool)
    dx, dy = x - center[0], y - center[1]
    for normal in _HEX_NORMAL_ANGLES + rotation:
        inside &= np.abs(dx * math.cos(normal) + dy * math.sin(normal)) <= flat_to_flat / 2 * (
            1 + EDGE_TOLERANCE
        )
    return inside


def hex_lattice_centres(rings: int, pitch: float, rotation: float = 0.0) -> np.ndarray:
    """Centres ``(m, 2)`` of a hexagonal lattice of ``rings`` rings around a central cell.

    The centre comes first, then each ring starting on the +y axis and turning clockwise
    (the order in which Henault 2005 lists the pistons of case 3).
    """
    if rings < 0:
        raise ValueError(f"rings must be >= 0, got {rings}")
    centres = [(0.0, 0.0)]
    # Neighbour directions clockwise from +y: 90, 30, -30, -90, -150, 150 degrees.
    directions = np.deg2rad(90.0 - 60.0 * np.arange(6)) + rotation
    unit = np.stack([np.cos(directions), np.sin(directions)], axis=1)
    for ring in range(1, rings + 1):
        for side in range(6):
            corner = ring * unit[side]
            step = unit[(side + 2) % 6]  # walk from this corner towards the next, clockwise
            for k in range(ring):
                centres.append(tuple(pitch * (corner + k * step)))
    return np.asarray(centres)


@dataclass(frozen=True)
class CircularPupil:
    """A circular pupil with an optional central obscuration and spider vanes.

    Parameters
    ----------
    radius : float
        Outer radius (m).
    obscuration_radius : float
        Radius of the central obscuration (m); 0 for none.
    spider_vanes, spider_width, spider_angle
        Number of radial vanes, their full width (m) and the angle of the first (rad).
    center : tuple of float
        Centre ``(x0, y0)`` in metres.
    """

    radius: float
    obscuration_radius: float = 0.0
    spider_vanes: int = 0
    spider_width: float = 0.0
    spider_angle: float = 0.0
    center: tuple[float, float] = (0.0, 0.0)

    def __post_init__(self) -> None:
        require_positive(radius=self.radius)
        if not 0 <= self.obscuration_radius < self.radius:
            raise ValueError(
                f"obscuration_radius must lie in [0, radius = {self.radius:g} m), "
                f"got {self.obscuration_radius:g} m"
            )
        if self.spider_vanes < 0 or (self.spider_vanes and self.spider_width <= 0):
            raise ValueError(
                f"spiders need spider_vanes >= 0 and spider_width > 0, got "
                f"{self.spider_vanes} vanes of {self.spider_width:g} m"
            )

    def inside(self, x: np.ndarray, y: np.ndarray) -> np.ndarray:
        dx, dy = x - self.center[0], y - self.center[1]
        inside = circle(dx, dy, self.radius)
        if self.obscuration_radius > 0:
            inside &= ~circle(dx, dy, self.obscuration_radius)
        if self.spider_vanes:
            inside &= spider_clear(dx, dy, self.spider_vanes, self.spider_width, self.spider_angle)
        return inside


@dataclass(frozen=True)
class HexSegmentedPupil:
    """A segmented mirror of flat-topped hexagons on a hexagonal lattice.

    ``rings = 1`` gives the 7 segments of Henault 2005 case 3, ``2`` gives 19 and ``3``
    gives 37 (18 and 36 without the central segment).

    Parameters
    ----------
    rings : int
        Rings of segments around the central one.
    flat_to_flat : float
        Flat-to-flat size of one segment (m), gaps excluded.
    gap : float
        Gap between neighbouring segments (m); the lattice pitch is ``flat_to_flat + gap``.
    include_centre : bool
        Keep the central segment (False models a central hole, as on a Cassegrain).
    center : tuple of float
        Centre of the lattice ``(x0, y0)`` in metres.
    """

    rings: int
    flat_to_flat: float
    gap: float = 0.0
    include_centre: bool = True
    center: tuple[float, float] = (0.0, 0.0)

    def __post_init__(self) -> None:
        if self.rings < 1:
            raise ValueError(f"rings must be >= 1, got {self.rings}")
        require_positive(flat_to_flat=self.flat_to_flat)
        if self.gap < 0:
            raise ValueError(f"gap must be >= 0, got {self.gap:g} m")

    @classmethod
    def inscribed(cls, radius: float, rings: int, gap: float = 0.0, **kwargs) -> HexSegmentedPupil:
        """The largest segmented pupil whose outermost vertex lies on a circle of ``radius``."""
        require_positive(radius=radius)
        if gap < 0:
            raise ValueError(f"gap must be >= 0, got {gap:g} m")

        def excess(flat_to_flat: float) -> float:
            return cls(rings, flat_to_flat, gap, **kwargs).outer_radius - radius

        # The outer vertex radius grows monotonically with the segment size; with vanishing
        # segments the gaps alone reach it: then no segment fits.
        smallest = 1e-9 * radius
        if rings and excess(smallest) >= 0:
            widest = radius / rings  # the outermost centre lies rings x pitch from the axis
            raise ValueError(
                f"segment gap {gap:g} m leaves no room for {rings} ring(s) of segments inside "
                f"the pupil radius {radius:g} m: the gap must stay below {widest:.3g} m"
            )
        return cls(rings, brentq(excess, smallest, 2 * radius, xtol=1e-15), gap, **kwargs)

    @property
    def pitch(self) -> float:
        """Centre-to-centre distance of neighbouring segments (m)."""
        return self.flat_to_flat + self.gap

    @property
    def centres(self) -> np.ndarray:
        """Segment centres ``(m, 2)`` in metres, numbered as :func:`hex_lattice_centres`."""
        centres = hex_lattice_centres(self.rings, self.pitch) + np.asarray(self.center)
        return centres if self.include_centre else centres[1:]

    @property
    def outer_radius(self) -> float:
        """Distance from the lattice centre to the farthest segment vertex (m)."""
        circumradius = self.flat_to_flat / math.sqrt(3)
        vertices = circumradius * np.exp(1j * np.deg2rad(60.0 * np.arange(6)))
        offsets = self.centres - np.asarray(self.center)
        reach = np.abs(offsets[:, 0, None] + 1j * offsets[:, 1, None] + vertices[None, :])
        return float(reach.max())

    def labels(self, x: np.ndarray, y: np.ndarray) -> np.ndarray:
        """Segment number of each point (index into :attr:`centres`), -1 outside all segments."""
        shape = np.broadcast_shapes(np.shape(x), np.shape(y))
        labels = np.full(shape, -1, dtype=np.int32)
        for k, (cx, cy) in enumerate(self.centres):
            labels[hexagon(x, y, self.flat_to_flat, (cx, cy))] = k
        return labels

    def inside(self, x: np.ndarray, y: np.ndarray) -> np.ndarray:
        return self.labels(x, y) >= 0

    def segment_opd(
        self,
        x: np.ndarray,
        y: np.ndarray,
        piston: np.ndarray,
        tip: np.ndarray | None = None,
        tilt: np.ndarray | None = None,
    ) -> np.ndarray:
        """OPD (m) of rigid segment motions: ``piston + tip (x - xc) + tilt (y - yc)``.

        Parameters
        ----------
        piston : array_like, shape (segments,)
            Piston of each segment in metres of OPD.
        tip, tilt : array_like, shape (segments,), optional
            OPD slopes along x and y (m/m) about each segment centre.
        """
        centres = self.centres
        count = len(centres)
        values = {"piston": piston, "tip": tip, "tilt": tilt}
        arrays = {}
        for name, value in values.items():
            arr = np.zeros(count) if value is None else np.asarray(value, dtype=float)
            if arr.shape != (count,):
                raise ValueError(f"{name} must have shape ({count},), got {arr.shape}")
            arrays[name] = arr
        x, y = np.broadcast_arrays(x, y)
        labels = self.labels(x, y)
        inside = labels >= 0
        k = labels[inside]
        opd = np.zeros(x.shape)
        opd[inside] = (
            arrays["piston"][k]
            + arrays["tip"][k] * (x[inside] - centres[k, 0])
            + arrays["tilt"][k] * (y[inside] - centres[k, 1])
        )
        return opd


def farther_than(mask: np.ndarray, pixel: float, reach: float) -> np.ndarray:
    """The pixels of ``mask`` (side ``pixel``) farther than ``reach`` (m) from every pixel
    outside it, beyond the array's edge counted outside: ``R - r`` of a disk for
    ``reach = r``, where a reference disk's average sees the support alone."""
    distance = ndimage.distance_transform_edt(np.pad(mask, 1))[1:-1, 1:-1] * pixel
    return mask & (distance > reach)


def disk_pixel_fraction(
    x: np.ndarray,
    y: np.ndarray,
    radius: float,
    pixel: float,
    center: tuple[float, float] = (0.0, 0.0),
    nodes: int = 32,
) -> np.ndarray:
    """Fraction of each square pixel (centres ``x``, ``y``, side ``pixel``) inside a disk.

    The overlap is exact along ``y`` (the chord of the circle, clipped to the pixel) and
    integrated along ``x`` by Gauss-Legendre quadrature, so, unlike sub-pixel sampling, it is a
    continuous function of the centre and the radius: a fitted reference can move smoothly.
    """
    require_positive(radius=radius, pixel=pixel)
    t, w = np.polynomial.legendre.leggauss(nodes)
    half = pixel / 2
    x = np.asarray(x, dtype=float)[..., None] - center[0]
    y = np.asarray(y, dtype=float)[..., None] - center[1]
    u = x + half * t  # quadrature abscissae across each pixel
    chord = np.sqrt(np.maximum(radius**2 - u**2, 0.0))
    low, high = y - half, y + half
    height = np.clip(chord, low, high) - np.clip(-chord, low, high)
    return (height * w).sum(axis=-1) * half / pixel**2


def transmission(
    aperture: Aperture, x: np.ndarray, y: np.ndarray, pixel: float, oversample: int | str = 1
) -> np.ndarray:
    """Fraction of each pixel of side ``pixel`` (m) that transmits.

    ``oversample = 1`` samples pixel centres (a hard 0/1 edge); ``k > 1`` averages ``inside``
    over a ``k x k`` sub-pixel grid, giving grey anti-aliased edges; ``"exact"`` gives the
    true area fraction of a :class:`CircularPupil` without spiders (see
    :func:`disk_pixel_fraction`), a continuous function of its centre and radius.
    """
    require_positive(pixel=pixel)
    if oversample == "exact":
        if not isinstance(aperture, CircularPupil) or aperture.spider_vanes:
            raise ValueError(
                "oversample='exact' needs a CircularPupil without spiders, got "
                f"{type(aperture).__name__}"
            )
        fraction = disk_pixel_fraction(x, y, aperture.radius, pixel, aperture.center)
        if aperture.obscuration_radius > 0:
            fraction -= disk_pixel_fraction(
                x, y, aperture.obscuration_radius, pixel, aperture.center
            )
        return fraction
    if not isinstance(oversample, (int, np.integer)) or oversample < 1:
        raise ValueError(f"oversample must be an integer >= 1 or 'exact', got {oversample!r}")
    if oversample == 1:
        return aperture.inside(x, y).astype(float)
    offsets = (np.arange(oversample) + 0.5) / oversample - 0.5
    total = np.zeros(np.broadcast_shapes(np.shape(x), np.shape(y)))
    for oy in offsets:
        for ox in offsets:
            total += aperture.inside(x + ox * pixel, y + oy * pixel)
    return total / oversample**2
