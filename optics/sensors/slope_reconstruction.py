r"""Wavefront from Shack-Hartmann slopes: zonal (Southwell) and modal (Zernike) least squares.

Both reconstructors are built once per lenslet geometry (the known pupil and the lenslets
used) and then cost one matrix-vector product per frame; a frame whose set of used lenslets
differs (a dark lenslet) gets its own matrix, built on demand and kept.

**Zonal, Southwell (1980) geometry.**  The unknowns are the OPD ``W_k`` at the centres of
the used lenslets; each pair of used neighbours ``a, b`` along ``x`` (and likewise ``y``)
gives one equation ``(W_b - W_a) / d = (s_a + s_b) / 2``, exact for a quadratic wavefront.
The least-squares solution (normal equations with a 1e-9 ridge that only fixes the free
piston) has no piston.  The map on
the pupil grid is then piecewise planar: a pupil sample in used lenslet ``k`` gets
``W_k + s_k . (r - c_k)``; a sample in an unused lenslet gets the plane of the nearest used
one.  Pistons between separated pupil regions and the lenslets' own internal structure are
invisible to slopes and come out as zero.

**Modal, Zernike.**  The interaction matrix holds, for each used lenslet and each Noll mode
``j >= 2``, the mean of ``dZ_j/dx`` and ``dZ_j/dy`` over the lenslet's pupil samples, weighted
by ``|a|^2`` (what a centre of gravity measures); the derivatives are analytic to rounding
(central differences of the polynomials, 1e-6 of the radius apart).  The coefficients are its
pseudo-inverse times the slopes; the map is their sum on the pupil.  The modes are normalised
on the disk inscribed in the lenslet array's square and centred on it.

Nothing here imports the forward model: a reconstructor sees the geometry and the slopes.
"""

from __future__ import annotations

from abc import ABC, abstractmethod

import numpy as np
from scipy.linalg import cho_factor, cho_solve

from tiwfs.optics.pupil.zernike import zernike, zernike_polar
from tiwfs.optics.sensors.centroiding import Slopes
from tiwfs.optics.sensors.shack_hartmann import LensletGeometry, require_count

#: Step of the modal derivatives, as a fraction of the normalisation radius.
DERIVATIVE_STEP = 1e-6
#: Ridge on the zonal normal equations, relative to their mean diagonal: it only fixes the
#: pistons (of each connected group of lenslets) that slopes leave free, at no visible cost.
PISTON_RIDGE = 1e-9
#: Set-ups kept for frames that lost lenslets (faint frames lose different ones each time).
KEPT_SETS = 8


def _least_squares(matrix: np.ndarray, ridge: bool) -> np.ndarray:
    """``(M^T M)^-1 M^T`` by a Cholesky factorisation of the normal equations.

    Cheaper than an SVD pseudo-inverse on a loaded machine (the matrices are a few hundred
    wide); with ``ridge`` the null space (pistons) gets a tiny ridge and hence zero.
    """
    normal = matrix.T @ matrix
    if ridge:
        normal += PISTON_RIDGE * np.trace(normal) / len(normal) * np.eye(len(normal))
    try:
        factor = cho_factor(normal)
    except np.linalg.LinAlgError:
        raise ValueError(
            f"the {matrix.shape[1]} unknowns are not all determined by the {matrix.shape[0]} "
            "slopes (singular normal equations)"
        ) from None
    return cho_solve(factor, matrix.T)


class _CachedByUsedSet(ABC):
    """One set-up per set of used lenslets (a frame may lose a dark lenslet); the full set
    and the :data:`KEPT_SETS` most recent others are kept."""

    def __init__(self, geometry: LensletGeometry) -> None:
        self.geometry = geometry
        self.support = geometry.amplitude > 0
        self._full = self._build(geometry.valid)
        self._others: dict[bytes, object] = {}

    def matrix(self, used: np.ndarray):
        """The set-up for the lenslets ``used`` (a subset of the valid ones)."""
        if np.array_equal(used, self.geometry.valid):
            return self._full
        if not used.any():
            raise ValueError("no lenslet has a measured slope: nothing to reconstruct")
        key = np.packbits(used).tobytes()
        if key not in self._others:
            if len(self._others) >= KEPT_SETS:
                del self._others[next(iter(self._others))]  # the oldest
            self._others[key] = self._build(used)
        return self._others[key]

    @abstractmethod
    def _build(self, used: np.ndarray):
        """The matrices of the reconstruction from the slopes of the lenslets ``used``."""

    def opd(self, slopes: Slopes) -> np.ndarray:
        """OPD map (m) on the pupil grid, NaN outside the pupil support."""
        if slopes.used.shape != self.geometry.valid.shape:
            raise ValueError(
                f"slopes of {slopes.used.shape} lenslets do not match the geometry's "
                f"{self.geometry.valid.shape}"
            )
        used = slopes.used & self.geometry.valid
        measured = np.concatenate([slopes.x[used], slopes.y[used]])
        out = np.full(self.geometry.grid.shape, np.nan)
        out[self.support] = self._evaluate(self.matrix(used), measured)
        return out

    @abstractmethod
    def _evaluate(self, built, measured: np.ndarray) -> np.ndarray:
        """The OPD on the support samples from the slopes ``measured`` (x then y)."""


def _neighbour_equations(used: np.ndarray, size: float) -> tuple[np.ndarray, np.ndarray]:
    """Southwell's difference matrix ``A`` (pairs x unknowns) and slope-averaging ``S``
    (pairs x 2 unknowns, x slopes then y slopes) over the used lenslets."""
    number = -np.ones(used.shape, dtype=int)
    number[used] = np.arange(int(used.sum()))
    count = int(used.sum())
    pairs = []
    for axis, offset in ((1, 0), (0, count)):
        a = number[:, :-1] if axis == 1 else number[:-1, :]
        b = number[:, 1:] if axis == 1 else number[1:, :]
        both = (a >= 0) & (b >= 0)
        pairs.extend((int(i), int(k), offset) for i, k in zip(a[both], b[both], strict=True))
    difference = np.zeros((len(pairs), count))
    average = np.zeros((len(pairs), 2 * count))
    for row, (i, k, offset) in enumerate(pairs):
        difference[row, i], difference[row, k] = -1 / size, 1 / size
        average[row, offset + i] = average[row, offset + k] = 0.5
    return difference, average


class SouthwellReconstructor(_CachedByUsedSet):
    """Zonal least-squares reconstruction on Southwell's geometry (see the module text).

    Parameters
    ----------
    geometry : LensletGeometry
        The lenslets on the known pupil.
    """

    name = "zonal (Southwell)"

    def _build(self, used: np.ndarray):
        geometry = self.geometry
        difference, average = _neighbour_equations(used, geometry.size)
        solve = _least_squares(difference, ridge=True) @ average  # (unknowns, 2 unknowns)
        # Each support sample: the used lenslet whose plane it takes, and its offset.
        cx, cy = geometry.centres
        centre_x = np.broadcast_to(cx[None, :], used.shape)[used]
        centre_y = np.broadcast_to(cy[:, None], used.shape)[used]
        x, y = (c[self.support] for c in geometry.grid.mesh())
        number = -np.ones(used.size, dtype=int)
        number[used.ravel()] = np.arange(int(used.sum()))
        lenslet = geometry.pupil_lenslet()[self.support]
        owner = np.where(lenslet >= 0, number[np.maximum(lenslet, 0)], -1)
        orphans = np.flatnonzero(owner < 0)
        if orphans.size:
            distance = np.hypot(
                x[orphans, None] - centre_x[None, :], y[orphans, None] - centre_y[None, :]
            )
            owner[orphans] = np.argmin(distance, axis=1)
        return solve, owner, x - centre_x[owner], y - centre_y[owner]

    def _evaluate(self, built, measured: np.ndarray) -> np.ndarray:
        solve, owner, dx, dy = built
        count = solve.shape[0]
        centres = solve @ measured
        return centres[owner] + measured[owner] * dx + measured[count + owner] * dy


class ZernikeReconstructor(_CachedByUsedSet):
    """Modal least-squares reconstruction on Noll Zernikes 2 .. (see the module text).

    Parameters
    ----------
    geometry : LensletGeometry
        The lenslets on the known pupil.
    radial_order : int
        Highest radial order fitted (modes 2 to ``(n + 1)(n + 2) / 2``), 1 to 30.
    """

    def __init__(self, geometry: LensletGeometry, radial_order: int) -> None:
        require_count("radial_order", radial_order, 1, 30)
        self.js = list(range(2, (radial_order + 1) * (radial_order + 2) // 2 + 1))
        self.centre = geometry.centre
        self.radius = geometry.array.subapertures * geometry.size / 2
        support = geometry.amplitude > 0
        x, y = (c[support] for c in geometry.grid.mesh())
        self.modes = self._modes(x, y)
        self.gradients = self._mean_gradients(geometry)
        super().__init__(geometry)

    @property
    def name(self) -> str:
        return f"modal (Zernike 2-{self.js[-1]})"

    def _modes(self, x: np.ndarray, y: np.ndarray) -> np.ndarray:
        """The modes at the points ``(x, y)`` (m), stacked first."""
        rho, theta = zernike_polar(x, y, self.radius, self.centre)
        return np.stack([zernike(j, rho, theta) for j in self.js])

    def _mean_gradients(self, geometry: LensletGeometry) -> np.ndarray:
        """``(2, modes, N, N)``: the |a|^2-weighted lenslet means of dZ/dx and dZ/dy."""
        cx, cy = geometry.centres
        dx, dy = geometry.offsets()
        # Every lenslet's samples as (N, N, m, m) coordinates; padding samples weigh 0.
        x = cx[None, :, None, None] + dx[None, :, None, :]
        y = cy[:, None, None, None] + dy[:, None, :, None]
        x, y = np.broadcast_arrays(x, y)
        weight = geometry.blocks(geometry.amplitude**2)
        total = np.maximum(weight.sum(axis=(2, 3)), np.finfo(float).tiny)
        step = DERIVATIVE_STEP * self.radius
        means = []
        for sx, sy in ((step, 0.0), (0.0, step)):
            slope = (self._modes(x + sx, y + sy) - self._modes(x - sx, y - sy)) / (2 * step)
            means.append((slope * weight).sum(axis=(3, 4)) / total)
        return np.stack(means)

    def _build(self, used: np.ndarray):
        interaction = np.concatenate(
            [self.gradients[0][:, used].T, self.gradients[1][:, used].T], axis=0
        )
        if interaction.shape[0] < interaction.shape[1]:
            raise ValueError(
                f"{interaction.shape[0]} slopes cannot fit {interaction.shape[1]} Zernike "
                "modes: lower radial_order"
            )
        return _least_squares(interaction, ridge=False)

    def _evaluate(self, built, measured: np.ndarray) -> np.ndarray:
        coefficients = built @ measured
        return coefficients @ self.modes
