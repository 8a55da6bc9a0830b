"""Toroidal surfaces: a conic-and-polynomial curve in the ``y-z`` plane swept about an axis
parallel to ``y`` (OpticStudio's toroidal surface), cylinders among them.

The ``y-z`` curve, of vertex curvature ``c``, conic ``k`` and coefficients ``a_i`` of
``y^(2i)``, is

    z_y(y) = c y^2 / (1 + sqrt(1 - (1 + k) c^2 y^2)) + sum_i a_i y^(2i);

swept about the axis ``z = R`` (``R`` the radius of rotation) it gives

    z(x, y) = R - sign(R) sqrt((R - z_y)^2 - x^2),

and for ``R = inf`` the cylinder ``z = z_y(y)``, flat along ``x``.  The ray's intersection
starts from the cylinder of the ``y-z`` section's conic (the
:class:`~tiwfs.optics.raytrace.surfaces.Shape` quadric met by the ray's ``y-z`` projection) and
is refined by a fixed number of Newton
steps; a ray not within :data:`~tiwfs.optics.raytrace.surfaces.ASPHERE_TOLERANCE` of the
surface after them misses it.  The paraxial data use ``c``, the ``y-z`` section's curvature.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from tiwfs.optics.raytrace.namespace import NUMPY, ArrayNamespace
from tiwfs.optics.raytrace.surfaces import Shape, Vector, gradient_normal, newton_intersect

NEWTON_STEPS = 12
"""Newton refinements from the symmetric conic's intersection."""


@dataclass(frozen=True)
class Toroid:
    """A toroidal surface (module docstring).

    Parameters
    ----------
    curvature : float
        Vertex curvature of the ``y-z`` section, 1/m.
    conic : float
        Its conic constant.
    aspheric : tuple of float
        Coefficients of ``y^2, y^4, ...`` (at most 7), SI units.
    rotation_radius : float
        Radius of rotation ``R`` about the axis parallel to ``y``, metres; ``inf`` for a
        cylinder.
    """

    curvature: Any = 0.0
    conic: Any = 0.0
    aspheric: tuple[Any, ...] = ()
    rotation_radius: Any = math.inf

    def __post_init__(self) -> None:
        if len(self.aspheric) > 7:
            raise ValueError(
                f"a toroid has at most 7 coefficients (y^2 .. y^14), got {len(self.aspheric)}"
            )
        if self.rotation_radius == 0:
            raise ValueError("rotation_radius must be non-zero (inf for a cylinder)")

    @property
    def radius(self) -> float:
        """Vertex radius of the ``y-z`` section, metres (``inf`` for a flat one)."""
        return math.inf if self.curvature == 0 else 1.0 / self.curvature

    def _curve(self, y: Any, ns: ArrayNamespace) -> tuple[Any, Any]:
        """``z_y(y)`` and its derivative."""
        c, k = self.curvature, self.conic
        root = ns.sqrt(ns.maximum(1.0 - (1.0 + k) * c * c * y * y, 1e-300))
        z = c * y * y / (1.0 + root)
        slope = c * y / root
        for i, a in enumerate(self.aspheric, start=1):
            z = z + a * y ** (2 * i)
            slope = slope + 2 * i * a * y ** (2 * i - 1)
        return z, slope

    def _sag_and_gradient(self, x: Any, y: Any, ns: ArrayNamespace) -> tuple[Any, Any, Any]:
        """``z(x, y)``, ``dz/dx`` and ``dz/dy``."""
        z_y, slope = self._curve(y, ns)
        radius = self.rotation_radius
        if isinstance(radius, int | float) and math.isinf(radius):
            return z_y, 0.0 * x, slope
        side = 1.0 if radius > 0 else -1.0
        q = radius - z_y
        s = ns.sqrt(ns.maximum(q * q - x * x, 1e-300))
        return radius - side * s, side * x / s, side * q * slope / s

    def sag(self, x: Any, y: Any, ns: ArrayNamespace = NUMPY) -> Any:
        """Surface height ``z(x, y)``."""
        return self._sag_and_gradient(x, y, ns)[0]

    def intersect(self, p: Vector, d: Vector, ns: ArrayNamespace = NUMPY) -> tuple[Any, Any]:
        """Distance along the unit direction ``d`` from ``p`` to the surface, and a hit flag
        (as :meth:`Shape.intersect <tiwfs.optics.raytrace.surfaces.Shape.intersect>`)."""
        with np.errstate(invalid="ignore", divide="ignore"):
            (x, y, z), (u, v, w) = p, d
            # The y-z section's conic swept along x: exact for a cylinder without polynomial.
            t, hit = Shape(self.curvature, self.conic).intersect(
                (0.0 * x, y, z), (0.0 * u, v, w), ns
            )
            return newton_intersect(self._sag_and_gradient, p, d, t, hit, ns, NEWTON_STEPS)

    def normal(self, p: Vector, ns: ArrayNamespace = NUMPY) -> Vector:
        """Unit surface normal at the point ``p`` on the surface, oriented towards ``+z``."""
        _, gx, gy = self._sag_and_gradient(p[0], p[1], ns)
        return gradient_normal(gx, gy, ns)
