r"""Shack-Hartmann lenslet array: its design and its geometry on a pupil grid.

A square array of ``N x N`` lenslets of side ``d`` and focal length ``f`` sits on an image of
the telescope pupil; each lenslet focuses its part of the beam on its own ``n_w x n_w``
pixels of pitch ``p``, so that the lenslet footprint on the detector is ``d = n_w p``.  The
pupil image is scaled by ``M``: the array spans the pupil's bounding box (``N d M`` pupil
metres), so a pupil coordinate ``x`` is ``x / M`` at the lenslets.  OPD is unchanged by the
relay, so an OPD slope ``s`` in the pupil is ``M s`` at the lenslets and the spot moves by::

    Delta = f M <dW/dx>        (the mean over the lenslet, weighted by intensity)

``spot sampling`` ``q = lambda f / (d p)`` is the number of pixels per ``lambda f / d`` (the
spot's first zero for a square lenslet): ``q = 2`` is Nyquist sampling of the spot intensity
(its spectrum reaches ``d / (lambda f)``).  The spot may move ``+-(n_w / 2) p`` before it
leaves its lenslet's pixels, i.e. ``+-n_w / (2 q)`` in units of ``lambda f / d``: the
dynamic range.

This module holds the design (:class:`LensletArray`) and the assignment of pupil pixels to
lenslets (:class:`LensletGeometry`), which both the spot simulation
(:mod:`tiwfs.optics.sensors.shack_hartmann_spots`) and the reconstruction
(:mod:`tiwfs.optics.sensors.slope_reconstruction`) use; it imports nothing of the forward model.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np

from tiwfs.optics.pupil.grid import PupilGrid
from tiwfs.optics.pupil.sampling import require_positive


@dataclass(frozen=True)
class LensletArray:
    """A square Shack-Hartmann lenslet array and its detector pixels.

    Parameters
    ----------
    subapertures : int
        Lenslets across the pupil's bounding box, 2 to 128.
    pitch : float
        Lenslet side ``d`` (m), at the lenslet plane.
    focal_length : float
        Lenslet focal length ``f`` (m).
    pixels : int
        Detector pixels across one lenslet, 2 to 64; the pixel pitch is ``pitch / pixels``.
    threshold : float
        Illumination threshold for partial subapertures: a lenslet is used when the light it
        receives is at least this fraction of a fully lit lenslet's, in ``(0, 1]``.
    """

    subapertures: int
    pitch: float
    focal_length: float
    pixels: int
    threshold: float = 0.5

    def __post_init__(self) -> None:
        require_count("subapertures", self.subapertures, 2, 128)
        require_count("pixels", self.pixels, 2, 64)
        require_positive(pitch=self.pitch, focal_length=self.focal_length)
        if not (0 < self.threshold <= 1):
            raise ValueError(f"threshold must lie in (0, 1], got {self.threshold!r}")

    @classmethod
    def designed(
        cls,
        subapertures: int,
        pixels: int,
        wavelength: float,
        sampling: float = 2.0,
        pitch: float = 150e-6,
        threshold: float = 0.5,
    ) -> LensletArray:
        """The array whose spots have ``sampling`` pixels per ``lambda f / d`` at ``wavelength``.

        ``f = sampling * p * d / lambda`` with ``p = d / pixels``: ``sampling = 2`` is Nyquist.
        """
        require_positive(wavelength=wavelength, sampling=sampling, pitch=pitch)
        focal = sampling * (pitch / pixels) * pitch / wavelength
        return cls(subapertures, pitch, focal, pixels, threshold)

    @property
    def pixel_pitch(self) -> float:
        """Detector pixel pitch ``p = d / n_w`` (m)."""
        return self.pitch / self.pixels

    def spot_sampling(self, wavelength: float) -> float:
        """Pixels per ``lambda f / d`` at ``wavelength`` (2 is Nyquist)."""
        return wavelength * self.focal_length / (self.pitch * self.pixel_pitch)

    def dynamic_range(self, wavelength: float) -> float:
        """Largest spot shift that stays on the lenslet's pixels, in ``lambda f / d``."""
        return self.pixels / (2 * self.spot_sampling(wavelength))

    @property
    def detector_pixels(self) -> int:
        """Pixels the detector reads: ``(N n_w)^2``."""
        return (self.subapertures * self.pixels) ** 2


def require_count(name: str, value: int, low: int, high: int) -> None:
    """Raise ``ValueError`` naming ``name`` unless ``value`` is an integer in ``[low, high]``."""
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)):
        raise ValueError(f"{name} must be an integer, got {value!r}")
    if not low <= value <= high:
        raise ValueError(f"{name} must lie in [{low}, {high}], got {value}")


def _lenslet_index(axis: np.ndarray, low: float, size: float, count: int) -> np.ndarray:
    """Lenslet index along one axis of each pupil sample (-1 outside the array).

    Sample centres on a lenslet boundary (to rounding) go to the upper lenslet, so that the
    assignment does not depend on how the pupil pixel was computed.
    """
    index = np.floor((axis - low) / size + 1e-9).astype(int)
    return np.where((index >= 0) & (index < count), index, -1)


@dataclass(frozen=True, eq=False)
class LensletGeometry:
    """Which pupil samples each lenslet sees, and which lenslets are lit enough to use.

    Build it with :meth:`on`.  Lenslet ``(i, j)`` is row ``i`` (along ``y``) and column ``j``.

    Attributes
    ----------
    array : LensletArray
        The design.
    grid : PupilGrid
        The pupil grid.
    amplitude : ndarray, shape (n, n)
        The known pupil transmission.
    low : tuple of float
        ``(x, y)`` pupil coordinates (m) of the array's lower-left corner.
    size : float
        Lenslet side in pupil metres, ``d M``.
    rows, cols : ndarray of int, shape (N, m)
        Pupil row / column indices each lenslet row / column covers, padded with ``n`` (an
        extra zero sample) to the widest, ``m`` samples.
    illumination : ndarray, shape (N, N)
        Light each lenslet receives over a fully lit lenslet's (``sum |a|^2 delta^2 / size^2``).
    valid : ndarray of bool, shape (N, N)
        ``illumination >= array.threshold``.
    """

    array: LensletArray
    grid: PupilGrid
    amplitude: np.ndarray
    low: tuple[float, float]
    size: float
    rows: np.ndarray
    cols: np.ndarray
    illumination: np.ndarray
    valid: np.ndarray

    @classmethod
    def on(cls, array: LensletArray, grid: PupilGrid, amplitude: np.ndarray) -> LensletGeometry:
        """Place ``array`` over the bounding box of the non-zero ``amplitude`` on ``grid``.

        Raises
        ------
        ValueError
            If ``amplitude`` does not have the grid's shape, is not finite in ``[0, 1]``, is
            empty, or gives lenslets narrower than 2 pupil samples.
        """
        amplitude = np.asarray(amplitude, dtype=float)
        if amplitude.shape != grid.shape:
            raise ValueError(
                f"amplitude shape {amplitude.shape} differs from the grid {grid.shape}"
            )
        if not np.all(np.isfinite(amplitude)) or amplitude.min() < 0 or amplitude.max() > 1:
            raise ValueError("amplitude must be finite and within [0, 1]")
        lit_rows = np.flatnonzero(amplitude.any(axis=1))
        lit_cols = np.flatnonzero(amplitude.any(axis=0))
        if lit_rows.size == 0:
            raise ValueError("amplitude is empty: no pupil sample transmits")
        count = array.subapertures
        # A square array over the larger side of the box, centred on the box.
        span = max(lit_rows[-1] - lit_rows[0], lit_cols[-1] - lit_cols[0]) + 1
        if span / count < 2:
            raise ValueError(
                f"subapertures = {count} gives {span / count:.3g} pupil samples per lenslet "
                f"across a {span}-sample pupil; at most {span // 2} lenslets fit (2 samples each)"
            )
        axis = grid.axis()
        centre_x = 0.5 * (axis[lit_cols[0]] + axis[lit_cols[-1]])
        centre_y = 0.5 * (axis[lit_rows[0]] + axis[lit_rows[-1]])
        size = span * grid.pixel / count
        geometry = cls._placed(array, grid, amplitude, (centre_x, centre_y), size)
        if not geometry.valid.any():
            raise ValueError(
                f"no lenslet receives threshold = {array.threshold:g} of a full lenslet's light "
                f"(the best receives {geometry.illumination.max():.3g})"
            )
        return geometry

    @classmethod
    def _placed(
        cls,
        array: LensletArray,
        grid: PupilGrid,
        amplitude: np.ndarray,
        centre: tuple[float, float],
        size: float,
    ) -> LensletGeometry:
        """The geometry of ``array`` centred on ``centre`` (m) with lenslets ``size`` m wide."""
        count = array.subapertures
        axis = grid.axis()
        low = (centre[0] - count * size / 2, centre[1] - count * size / 2)
        rows = cls._members(_lenslet_index(axis, low[1], size, count), count, grid.n)
        cols = cls._members(_lenslet_index(axis, low[0], size, count), count, grid.n)
        power = np.pad(amplitude**2, ((0, 1), (0, 1)))
        lit = power[rows[:, None, :, None], cols[None, :, None, :]].sum(axis=(2, 3))
        illumination = lit * grid.pixel**2 / size**2
        valid = illumination >= array.threshold * (1 - 1e-9)
        return cls(array, grid, amplitude, low, size, rows, cols, illumination, valid)

    def refined(self, factor: int) -> LensletGeometry:
        """The same lenslets on a pupil grid ``factor`` times finer (each sample split into
        ``factor x factor``, the amplitude repeated); :attr:`valid` is kept as it is."""
        grid = self.grid
        fine = PupilGrid(
            grid.n * factor, grid.pixel / factor, grid.origin * factor + (factor - 1) / 2
        )
        amplitude = np.repeat(np.repeat(self.amplitude, factor, axis=0), factor, axis=1)
        placed = self._placed(self.array, fine, amplitude, self.centre, self.size)
        return replace(placed, valid=self.valid)

    @staticmethod
    def _members(index: np.ndarray, count: int, pad: int) -> np.ndarray:
        """``(count, m)`` sample indices of each lenslet along one axis, padded with ``pad``."""
        groups = [np.flatnonzero(index == k) for k in range(count)]
        width = max(len(g) for g in groups)
        return np.array([np.pad(g, (0, width - len(g)), constant_values=pad) for g in groups])

    @property
    def magnification(self) -> float:
        """Pupil metres per lenslet-plane metre, ``M``."""
        return self.size / self.array.pitch

    @property
    def centre(self) -> tuple[float, float]:
        """Pupil coordinates ``(x, y)`` (m) of the array's centre."""
        half = self.array.subapertures * self.size / 2
        return self.low[0] + half, self.low[1] + half

    @property
    def centres(self) -> tuple[np.ndarray, np.ndarray]:
        """Pupil coordinates (m) of the lenslet centres: ``x`` of shape ``(N,)``, ``y`` ``(N,)``."""
        k = np.arange(self.array.subapertures) + 0.5
        return self.low[0] + k * self.size, self.low[1] + k * self.size

    def offsets(self) -> tuple[np.ndarray, np.ndarray]:
        """Pupil coordinates (m) of each lenslet's samples from its centre, ``(N, m)`` each
        for ``x`` (from :attr:`cols`) and ``y`` (from :attr:`rows`); padding samples get 0."""
        axis = np.append(self.grid.axis(), 0.0)
        cx, cy = self.centres
        dx = np.where(self.cols < self.grid.n, axis[self.cols] - cx[:, None], 0.0)
        dy = np.where(self.rows < self.grid.n, axis[self.rows] - cy[:, None], 0.0)
        return dx, dy

    def blocks(self, values: np.ndarray) -> np.ndarray:
        """``values`` on the pupil grid cut into the lenslets' samples, shape ``(N, N, m, m)``
        indexed ``[i, j, row, column]``; padding samples are 0."""
        padded = np.pad(values, ((0, 1), (0, 1)))
        return padded[self.rows[:, None, :, None], self.cols[None, :, None, :]]

    def pupil_lenslet(self) -> np.ndarray:
        """Flat index ``i N + j`` of the lenslet each pupil sample lies in (-1 outside)."""
        count = self.array.subapertures
        axis = self.grid.axis()
        col = _lenslet_index(axis, self.low[0], self.size, count)[None, :]
        row = _lenslet_index(axis, self.low[1], self.size, count)[:, None]
        return np.where((row >= 0) & (col >= 0), row * count + col, -1)

    def nyquist_note(self, wavelength: float) -> str:
        """One line: spot sampling and dynamic range at ``wavelength``."""
        q = self.array.spot_sampling(wavelength)
        kind = "Nyquist" if math.isclose(q, 2.0, rel_tol=1e-6) else "not Nyquist"
        return (
            f"{q:.3g} pixels per lambda f/d ({kind}), dynamic range "
            f"+-{self.array.dynamic_range(wavelength):.3g} lambda f/d"
        )
