"""Surface shapes, apertures and the per-surface ray math (intersection, normal, reflect, refract).

Every function works in the surface's local frame: vertex at the origin, optical axis ``+z``.
The sag of a surface of vertex curvature ``c``, conic constant ``k`` and even aspheric
coefficients ``a_1..a_8`` (of ``rho = x^2 + y^2`` to the powers 1..8, i.e. ``r^2..r^16``) is

    z(rho) = c rho / (1 + sqrt(1 - (1 + k) c^2 rho)) + sum_i a_i rho^i.

The math is branch-free over rays: it is written against an
:class:`~tiwfs.optics.raytrace.namespace.ArrayNamespace`, so that it traces numpy arrays and casadi
symbols alike.  Vectors travel as ``(x, y, z)`` tuples of arrays (or symbols).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from tiwfs.optics.raytrace.namespace import NUMPY, ArrayNamespace

Vector = tuple[Any, Any, Any]

NEWTON_STEPS = 5
"""Newton refinements of the conic root on an aspheric surface (fixed: no data-dependent loop).
Each step squares the relative error of the previous one; five take a conic start within a
micrometre to rounding for any sensible asphere."""

ASPHERE_TOLERANCE = 1e-10
"""Largest sag residual (metres) of an aspheric intersection counted as a hit."""


def _check_length(name: str, value: float, allow_zero: bool = True) -> None:
    """Raise if a length that must be non-negative (or positive) is not."""
    if isinstance(value, int | float) and (value < 0 or (value == 0 and not allow_zero)):
        limit = ">= 0" if allow_zero else "> 0"
        raise ValueError(f"{name} must be {limit} m, got {value}")


@dataclass(frozen=True)
class CircularAperture:
    """Clear circular or annular aperture, optionally decentred (off-axis sections).

    Parameters
    ----------
    semi_diameter : float
        Outer radius in metres, > 0.
    inner_radius : float
        Radius of a central obscuration in metres (0: none).
    center : tuple of float
        ``(x, y)`` of the aperture centre in the surface's local frame, metres.
    """

    semi_diameter: float
    inner_radius: float = 0.0
    center: tuple[float, float] = (0.0, 0.0)

    def __post_init__(self) -> None:
        _check_length("semi_diameter", self.semi_diameter, allow_zero=False)
        _check_length("inner_radius", self.inner_radius)
        if self.inner_radius >= self.semi_diameter:
            raise ValueError(
                f"inner_radius {self.inner_radius} m must be smaller than semi_diameter "
                f"{self.semi_diameter} m"
            )

    def contains(self, x: Any, y: Any, ns: ArrayNamespace = NUMPY) -> Any:
        """Condition true where ``(x, y)`` lies in the clear area."""
        rho = (x - self.center[0]) ** 2 + (y - self.center[1]) ** 2
        inside = rho <= self.semi_diameter**2
        if self.inner_radius > 0:
            inside = ns.logical_and(inside, rho >= self.inner_radius**2)
        return inside

    @property
    def extent(self) -> float:
        """Largest distance of a clear point from the vertex, metres."""
        return self.semi_diameter + math.hypot(*self.center)


@dataclass(frozen=True)
class _HalfWidths:
    """Half widths ``half_x`` and ``half_y`` (metres, > 0) about ``center``."""

    half_x: float
    half_y: float
    center: tuple[float, float] = (0.0, 0.0)

    def __post_init__(self) -> None:
        _check_length("half_x", self.half_x, allow_zero=False)
        _check_length("half_y", self.half_y, allow_zero=False)


@dataclass(frozen=True)
class RectangularAperture(_HalfWidths):
    """Clear rectangle of half-widths ``half_x`` and ``half_y`` centred on ``center``."""

    def contains(self, x: Any, y: Any, ns: ArrayNamespace = NUMPY) -> Any:
        """Condition true where ``(x, y)`` lies in the clear area."""
        return ns.logical_and(
            ns.fabs(x - self.center[0]) <= self.half_x, ns.fabs(y - self.center[1]) <= self.half_y
        )

    @property
    def extent(self) -> float:
        """Largest distance of a clear point from the vertex, metres."""
        return math.hypot(self.half_x + abs(self.center[0]), self.half_y + abs(self.center[1]))


@dataclass(frozen=True)
class EllipticalAperture(_HalfWidths):
    """Clear ellipse of semi-axes ``half_x`` and ``half_y`` centred on ``center``."""

    def contains(self, x: Any, y: Any, ns: ArrayNamespace = NUMPY) -> Any:
        """Condition true where ``(x, y)`` lies in the clear area."""
        u, v = (x - self.center[0]) / self.half_x, (y - self.center[1]) / self.half_y
        return u * u + v * v <= 1.0

    @property
    def extent(self) -> float:
        """Largest distance of a clear point from the vertex, metres."""
        return max(self.half_x, self.half_y) + math.hypot(*self.center)


@dataclass(frozen=True)
class Obscuration:
    """An opaque area on an otherwise clear surface: the rays inside ``blocked`` are stopped
    (a ring between a circular aperture's inner and outer radii, an ellipse, a rectangle)."""

    blocked: CircularAperture | RectangularAperture | EllipticalAperture

    @property
    def center(self) -> tuple[float, float]:
        """The blocked area's centre."""
        return self.blocked.center

    def contains(self, x: Any, y: Any, ns: ArrayNamespace = NUMPY) -> Any:
        """Condition true where ``(x, y)`` lies outside the blocked area."""
        return ns.where(self.blocked.contains(x, y, ns), False, True)

    @property
    def extent(self) -> float:
        """The blocked area's extent (the clear area has no edge), metres."""
        return self.blocked.extent


Aperture = CircularAperture | RectangularAperture | EllipticalAperture | Obscuration


@dataclass(frozen=True)
class Shape:
    """Rotationally symmetric surface shape.

    Parameters
    ----------
    curvature : float
        Vertex curvature ``1 / radius`` in 1/m (0: plane).
    conic : float
        Conic constant ``k`` (0 sphere, -1 paraboloid, < -1 hyperboloid, between -1 and 0
        prolate ellipsoid, > 0 oblate ellipsoid).
    aspheric : tuple of float
        Coefficients of ``rho^1 .. rho^n`` (``r^2 .. r^2n``, ``n <= 8``), SI units.
    """

    curvature: Any = 0.0
    conic: Any = 0.0
    aspheric: tuple[Any, ...] = ()

    def __post_init__(self) -> None:
        if len(self.aspheric) > 8:
            raise ValueError(
                f"aspheric holds {len(self.aspheric)} coefficients; at most 8 (r^2 .. r^16)"
            )

    @classmethod
    def from_radius(cls, radius: float, conic: float = 0.0, aspheric=()) -> Shape:
        """Shape from a radius of curvature in metres (``inf`` for a plane)."""
        if radius == 0:
            raise ValueError("radius must be non-zero (use inf for a plane)")
        return cls(0.0 if math.isinf(radius) else 1.0 / radius, conic, tuple(aspheric))

    @property
    def radius(self) -> float:
        """Vertex radius of curvature in metres (``inf`` for a plane)."""
        return math.inf if self.curvature == 0 else 1.0 / self.curvature

    def sag(self, x: Any, y: Any, ns: ArrayNamespace = NUMPY) -> Any:
        """Surface height ``z(x, y)``; outside the conic's domain the root is clamped at 0."""
        rho = x * x + y * y
        c, k = self.curvature, self.conic
        root = ns.sqrt(ns.maximum(1.0 - (1.0 + k) * c * c * rho, 0.0))
        z = c * rho / (1.0 + root)
        return z + _polynomial(self.aspheric, rho)

    def intersect(self, p: Vector, d: Vector, ns: ArrayNamespace = NUMPY) -> tuple[Any, Any]:
        """Distance along the unit direction ``d`` from ``p`` to the surface, and a hit flag.

        The conic is the quadric ``c (x^2 + y^2 + (1 + k) z^2) - 2 z = 0``; of its two roots
        the one on the vertex's sheet is taken in the cancellation-free form
        ``t = -C / (B + sign(B) sqrt(B^2 - A C))`` from the vertex's tangent plane, exact for
        planes (``A = 0``) and far from the vertex alike, the other root being taken where
        that one falls on the wrong sheet.  Aspheric terms are then met by a fixed number of
        Newton steps.

        Returns
        -------
        t : array
            Signed distance (negative when the surface lies behind ``p``); 0 where missed.
        hit : array of bool
            False where the ray misses the surface or meets it outside the conic's domain.
        """
        with np.errstate(invalid="ignore", divide="ignore"):
            return self._intersect(p, d, ns)

    def _intersect(self, p: Vector, d: Vector, ns: ArrayNamespace) -> tuple[Any, Any]:
        """:meth:`intersect` without the floating-point warnings context."""
        c, k = self.curvature, self.conic
        (x, y, z), (u, v, w) = p, d
        # Move to the vertex's tangent plane first: from there the first root below is the
        # sag formula itself, free of cancellation for any curvature.  Failures (no real
        # root, a ray parallel to the plane) propagate as NaN or inf into t, are caught by the
        # finite and sheet tests at the end and are replaced by 0, so no NaN leaves.
        t0 = -z / w
        if isinstance(c, int | float) and c == 0 and not self.aspheric:
            hit = ns.fabs(t0) < math.inf
            return ns.where(hit, t0, 0.0), hit
        x, y = x + t0 * u, y + t0 * v
        a = c * (u * u + v * v + (1.0 + k) * w * w)
        b = c * (x * u + y * v) - w
        cc = c * (x * x + y * y)
        root = ns.sqrt(b * b - a * cc)
        q = b + ns.where(b >= 0.0, root, -root)
        first = -cc / q
        # The other root (-q / A) serves where the first lies on the wrong sheet: the far side
        # of a sphere, or an off-axis section met from behind its tangent plane.
        t1 = ns.where(self._on_sheet(first * w, ns), first, -q / a)
        if self.aspheric:
            for _ in range(NEWTON_STEPS):
                hx, hy = x + t1 * u, y + t1 * v
                slope = self._sag_slope(hx * hx + hy * hy, ns)
                residual = t1 * w - self.sag(hx, hy, ns)
                t1 = t1 - residual / (w - 2.0 * slope * (hx * u + hy * v))
            hx, hy = x + t1 * u, y + t1 * v
            # The conic term is real only where 1 - (1 + k) c^2 rho >= 0, and a ray whose
            # Newton steps have not met the surface (a grazing ray on a steep asphere) misses.
            converged = ns.fabs(t1 * w - self.sag(hx, hy, ns)) <= ASPHERE_TOLERANCE
            hit = ns.logical_and(1.0 - (1.0 + k) * c * c * (hx * hx + hy * hy) >= 0.0, converged)
        else:
            hit = self._on_sheet(t1 * w, ns)
        t = t0 + t1
        hit = ns.logical_and(hit, ns.fabs(t) < math.inf)
        return ns.where(hit, t, 0.0), hit

    def _on_sheet(self, z: Any, ns: ArrayNamespace) -> Any:
        """True where height ``z`` of a quadric point lies on the vertex's sheet.

        There ``1 - c (1 + k) z = sqrt(1 - (1 + k) c^2 rho) >= 0``; the far side of a sphere or
        an ellipsoid and a hyperboloid's second sheet have it negative.
        """
        return 1.0 - self.curvature * (1.0 + self.conic) * z >= 0.0

    def _sag_slope(self, rho: Any, ns: ArrayNamespace) -> Any:
        """``dz / drho``: half the radial slope divided by ``r``, finite on the axis."""
        c, k = self.curvature, self.conic
        slope = c / (2.0 * ns.sqrt(ns.maximum(1.0 - (1.0 + k) * c * c * rho, 1e-300)))
        for power, coefficient in enumerate(self.aspheric[1:], start=2):
            slope = slope + power * coefficient * rho ** (power - 1)
        if self.aspheric:
            slope = slope + self.aspheric[0]
        return slope

    def normal(self, p: Vector, ns: ArrayNamespace = NUMPY) -> Vector:
        """Unit surface normal at the point ``p`` on the surface, oriented towards ``+z``."""
        x, y, z = p
        c, k = self.curvature, self.conic
        if self.aspheric:
            slope = self._sag_slope(x * x + y * y, ns)
            nx, ny, nz = -2.0 * slope * x, -2.0 * slope * y, 1.0
        else:
            # Gradient of the quadric: no square root, exact on every conic and off-axis.
            nx, ny, nz = -c * x, -c * y, 1.0 - c * (1.0 + k) * z
        norm = 1.0 / ns.sqrt(nx * nx + ny * ny + nz * nz)
        return nx * norm, ny * norm, nz * norm


def newton_intersect(sag_and_gradient, p: Vector, d: Vector, t: Any, hit: Any, ns, steps: int):
    """Refine the distance ``t`` along ``d`` from ``p`` to the surface ``z = sag(x, y)`` by
    ``steps`` Newton steps (``sag_and_gradient(x, y, ns)``: the sag, ``dz/dx``, ``dz/dy``);
    the hit flag is kept only where the point lands within :data:`ASPHERE_TOLERANCE` of it."""
    (x, y, z), (u, v, w) = p, d
    for _ in range(steps):
        hx, hy, hz = x + t * u, y + t * v, z + t * w
        sag, gx, gy = sag_and_gradient(hx, hy, ns)
        t = t - (hz - sag) / (w - gx * u - gy * v)
    sag = sag_and_gradient(x + t * u, y + t * v, ns)[0]
    on = ns.logical_and(ns.fabs(z + t * w - sag) <= ASPHERE_TOLERANCE, ns.fabs(t) < math.inf)
    hit = ns.logical_and(hit, on)
    return ns.where(hit, t, 0.0), hit


def gradient_normal(gx: Any, gy: Any, ns) -> Vector:
    """Unit normal, towards ``+z``, of a surface ``z(x, y)`` of gradient ``(gx, gy)``."""
    norm = 1.0 / ns.sqrt(gx * gx + gy * gy + 1.0)
    return -gx * norm, -gy * norm, norm


def _polynomial(coefficients: tuple[Any, ...], rho: Any) -> Any:
    """``sum_i a_i rho^i`` (i from 1) by Horner's rule; 0 for no coefficients."""
    total = 0.0
    for coefficient in reversed(coefficients):
        total = (total + coefficient) * rho
    return total


def dot(a: Vector, b: Vector) -> Any:
    """Component-wise dot product of two vectors of arrays."""
    return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]


def reflect(d: Vector, normal: Vector) -> Vector:
    """Mirror reflection ``d - 2 (d . N) N``; either orientation of ``N`` gives the same ray."""
    twice = 2.0 * dot(d, normal)
    return d[0] - twice * normal[0], d[1] - twice * normal[1], d[2] - twice * normal[2]


def refract(
    d: Vector, normal: Vector, n_before: Any, n_after: Any, ns: ArrayNamespace = NUMPY
) -> tuple[Vector, Any]:
    """Vector Snell's law for a unit direction ``d`` crossing from index ``n_before``.

    Returns
    -------
    direction : vector
        Refracted unit direction ``mu d + (cos T - mu cos I) N``, with ``mu = n / n'`` and
        ``N`` turned to the side the ray goes; ``d`` itself where the ray is totally
        internally reflected.
    transmitted : array of bool
        False where total internal reflection occurs.
    """
    cos_i = dot(d, normal)
    sign = ns.where(cos_i >= 0.0, 1.0, -1.0)
    cos_i = cos_i * sign
    mu = n_before / n_after
    cos_t_sq = 1.0 - mu * mu * (1.0 - cos_i * cos_i)
    transmitted = cos_t_sq >= 0.0
    gain = (ns.sqrt(ns.maximum(cos_t_sq, 0.0)) - mu * cos_i) * sign
    gain = ns.where(transmitted, gain, 0.0)
    mu = ns.where(transmitted, mu, 1.0)
    return (
        (mu * d[0] + gain * normal[0], mu * d[1] + gain * normal[1], mu * d[2] + gain * normal[2]),
        transmitted,
    )


@dataclass(frozen=True)
class Grating:
    """A ruled grating on a surface: lines parallel to the local ``x`` axis, equally spaced in
    ``y`` (the surface cut by the planes ``y = k / frequency``), as OpticStudio's diffraction
    grating surface.

    Parameters
    ----------
    frequency : float
        Lines per metre along ``y``.
    order : float
        Diffraction order ``m``.
    """

    frequency: float
    order: float

    def __post_init__(self) -> None:
        if not self.frequency >= 0:
            raise ValueError(f"grating frequency must be >= 0 lines/m, got {self.frequency}")


def diffract(
    d: Vector,
    normal: Vector,
    n_before: Any,
    n_after: Any,
    grating: Grating,
    wavelength: Any,
    mirror: bool,
    ns: ArrayNamespace = NUMPY,
) -> tuple[Vector, Any]:
    """The grating equation in vector form: the tangential part of ``n d`` gains
    ``m lambda f`` times the in-surface direction across the lines, ``p = y - (y . N) N``;
    the normal part follows from the unit length, on the far side for a transmission grating
    and on the near side for a reflection one (``n_after = n_before``).

    Returns
    -------
    direction : vector
        Diffracted unit direction (``d`` itself where the order is evanescent).
    propagating : array of bool
        False where the order does not propagate.
    """
    cos_i = dot(d, normal)
    sign = ns.where(cos_i >= 0.0, 1.0, -1.0)
    kick = grating.order * wavelength * grating.frequency
    across = (-normal[1] * normal[0], 1.0 - normal[1] * normal[1], -normal[1] * normal[2])
    tangent = tuple(n_before * (d[i] - cos_i * normal[i]) + kick * across[i] for i in range(3))
    squared = n_after * n_after - dot(tangent, tangent)
    propagating = squared >= 0.0
    root = ns.sqrt(ns.maximum(squared, 0.0)) * (-sign if mirror else sign)
    out = tuple((tangent[i] + root * normal[i]) / n_after for i in range(3))
    return tuple(ns.where(propagating, out[i], d[i]) for i in range(3)), propagating


@dataclass(frozen=True)
class IdealLens:
    """A perfect thin lens on a plane surface (OpticStudio's ``PARAXIAL`` surface), in air.

    A ray meeting the lens at ``(x, y)`` with direction tangents ``t = (l, m) / |n|`` (per unit
    length along the light) leaves with ``t' = t - (x, y) / focal_length``: every bundle from a
    point of any plane meets again at the conjugate point, and parallel rays meet on the focal
    plane.  The optical path gains what makes the wave from the point at ``conjugate`` leave as
    a perfect spherical wave to its image at ``image_conjugate``, zero at the vertex:
    ``sgn(s)(|p - O| - |O|) - sgn(s')(|I - p| - |I|)``, ``O = p + s t`` and ``I = p + s' t'``
    the points the ray comes from and goes to (the plane waves' ``-p.d`` and ``p.d'`` where
    they are infinite).

    Parameters
    ----------
    focal_length : float
        Metres; negative for a diverging lens.
    conjugate : float
        Signed distance along the light from the lens to the point the incoming axial beam
        comes from (negative: a real object before the lens; positive: a virtual one), ``-inf``
        for a collimated beam.  The ray mapping holds for any beam; the optical path is exact
        for beams from points of this plane (the ``.zmx`` reader sets it from the paraxial
        marginal ray at the primary wavelength).
    """

    focal_length: float
    conjugate: float = -math.inf

    def __post_init__(self) -> None:
        if not (math.isfinite(self.focal_length) and self.focal_length != 0.0):
            raise ValueError(f"focal length must be finite and non-zero, got {self.focal_length}")
        if math.isnan(self.conjugate):
            raise ValueError("the conjugate distance must be a number or infinite")

    @property
    def image_conjugate(self) -> float:
        """Signed distance along the light to the image of the point at ``conjugate``."""
        if self.conjugate == 0.0:
            return 0.0  # a point on the lens is its own image
        vergence = 1.0 / self.conjugate + 1.0 / self.focal_length
        return math.inf if vergence == 0.0 else 1.0 / vergence


def ideal_deflect(lens: IdealLens, p: Vector, d: Vector, ns: ArrayNamespace = NUMPY):
    """The direction leaving an :class:`IdealLens` at ``p`` (local frame, on its plane) and
    the optical path it adds (metres, in air)."""
    along = ns.fabs(d[2])
    sense = d[2] / along
    tx, ty = d[0] / along, d[1] / along
    ux, uy = tx - p[0] / lens.focal_length, ty - p[1] / lens.focal_length
    norm = ns.sqrt(ux * ux + uy * uy + 1.0)
    out = (ux / norm, uy / norm, sense / norm)
    r2 = p[0] * p[0] + p[1] * p[1]

    def excess(s, sx, sy):
        """``|P - p| - |P|`` for ``P = p + s (sx, sy, 1)`` (cancellation-free)."""
        far = abs(s) * ns.sqrt(1.0 + sx * sx + sy * sy)
        near = ns.sqrt((p[0] + s * sx) ** 2 + (p[1] + s * sy) ** 2 + s * s)
        return (-r2 - 2.0 * s * (p[0] * sx + p[1] * sy)) / (far + near)

    def wave(s, sx, sy, direction, sign):
        """The path a wave from (sign 1) or to (sign -1) the point at ``s`` gives, less the
        vertex's; a plane wave's ``-p.d`` (``p.d'``) where ``s`` is infinite; nothing for a
        point on the lens, whose bundle passes through one point."""
        if math.isinf(s):
            return -sign * (p[0] * direction[0] + p[1] * direction[1])
        if s == 0.0:
            return 0.0 * r2
        return sign * math.copysign(1.0, s) * excess(s, sx, sy)

    incoming = wave(lens.conjugate, tx, ty, d, 1.0)
    outgoing = wave(lens.image_conjugate, ux, uy, out, -1.0)
    return out, incoming + outgoing
