"""The pupil grid: ``n x n`` square samples of one pitch, the origin on one index.

Every pupil-plane array of the engine (the simulated arms, the OTF maps, the ray-traced OPD
maps) is indexed ``[y, x]`` with the coordinate of index ``k`` equal to ``(k - origin) *
pixel`` metres; the origin is index ``n // 2`` (docs/conventions.md), where the FFT puts the
zero frequency.  :class:`PupilGrid` is that convention written once.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class PupilGrid:
    """``n x n`` pupil samples of side ``pixel`` metres, coordinate 0 on index ``origin``.

    Parameters
    ----------
    n : int
        Samples per side (>= 1).
    pixel : float
        Sample spacing, metres (finite, > 0).
    origin : float, optional
        Index of coordinate 0 on both axes; default ``n // 2``.
    """

    n: int
    pixel: float
    origin: float | None = None

    def __post_init__(self) -> None:
        if not isinstance(self.n, (int, np.integer)) or isinstance(self.n, bool) or self.n < 1:
            raise ValueError(f"n must be an integer >= 1, got {self.n!r}")
        if not (math.isfinite(self.pixel) and self.pixel > 0):
            raise ValueError(f"pixel must be a finite positive number, got {self.pixel!r}")
        if self.origin is None:
            object.__setattr__(self, "origin", self.n // 2)
        elif not math.isfinite(self.origin):
            raise ValueError(f"origin must be finite, got {self.origin!r}")

    @classmethod
    def from_samples(cls, n: int, diameter: float, samples: float) -> PupilGrid:
        """The grid with ``samples`` pixels across ``diameter`` metres (``pixel = D / samples``).

        Raises
        ------
        ValueError
            If ``samples`` is not a finite number > 0.
        """
        if not (math.isfinite(samples) and samples > 0):
            raise ValueError(f"samples must be a finite number > 0, got {samples!r}")
        return cls(n, diameter / samples)

    @property
    def shape(self) -> tuple[int, int]:
        """Array shape ``(n, n)``."""
        return (self.n, self.n)

    def axis(self) -> np.ndarray:
        """1-D coordinates (m) of the indices ``0 .. n-1``, the same on both axes."""
        return (np.arange(self.n) - self.origin) * self.pixel

    def coordinates(self) -> tuple[np.ndarray, np.ndarray]:
        """Broadcastable ``(x, y)`` coordinates (m): ``x`` of shape ``(1, n)``, ``y`` ``(n, 1)``."""
        axis = self.axis()
        return axis[None, :], axis[:, None]

    def mesh(self) -> tuple[np.ndarray, np.ndarray]:
        """Full ``(n, n)`` arrays ``(x, y)`` of the coordinates (m)."""
        return np.broadcast_arrays(*self.coordinates())

    @property
    def bounds(self) -> tuple[float, float]:
        """Outer edges ``(low, high)`` (m) of pixels 0 and ``n - 1``: pixel ``k`` covers
        ``[(k - origin - 1/2), (k - origin + 1/2)]`` pixels."""
        return -(self.origin + 0.5) * self.pixel, (self.n - self.origin - 0.5) * self.pixel

    def check_disk_inside(self, name: str, centre: tuple[float, float], radius: float) -> None:
        """Raise unless the disk of ``radius`` (m) at ``centre = (x, y)`` lies inside the grid.

        Raises
        ------
        ValueError
            Naming ``name``, the axis, the disk's span and the grid's bounds.
        """
        low, high = self.bounds
        for axis, value in zip(("x", "y"), centre, strict=True):
            if value - radius < low or value + radius > high:
                raise ValueError(
                    f"the {name} spans {axis} = [{value - radius:g}, {value + radius:g}] m, "
                    f"outside the {self.n} x {self.n} pupil grid [{low:g}, {high:g}] m"
                )
