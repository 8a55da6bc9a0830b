"""Zernike polynomials in Noll's (1976) ordering and normalisation, and fits on any pupil mask.

Every mode has unit RMS over the unit disk, so a coefficient is the RMS of its term there and
the squared coefficients add up to the wavefront variance on a full circular pupil.  Pupil
coordinates follow the project convention: metres, arrays indexed ``[y, x]``, angles measured
from +x towards +y.
"""

from __future__ import annotations

import math
import warnings
from collections.abc import Mapping, Sequence

import numpy as np
from scipy.special import eval_jacobi

from tiwfs.optics.pupil.sampling import require_positive


def noll_to_nm(j: int) -> tuple[int, int]:
    """Radial order ``n`` and signed azimuthal frequency ``m`` of Noll index ``j``.

    Parameters
    ----------
    j : int
        Noll index, ``j >= 1``.

    Returns
    -------
    n, m : int
        ``m > 0`` is a cosine term, ``m < 0`` a sine term: Noll gives even ``j`` the cosine
        and odd ``j`` the sine of each ``m != 0`` pair.

    Raises
    ------
    ValueError
        If ``j`` is not an integer >= 1.
    """
    if isinstance(j, bool) or not isinstance(j, (int, np.integer)) or j < 1:
        raise ValueError(f"Noll index j must be an integer >= 1, got {j!r}")
    j = int(j)
    # Radial order n holds the Noll indices n(n+1)/2 + 1 ... (n+1)(n+2)/2.
    n = (math.isqrt(8 * (j - 1) + 1) - 1) // 2
    p = j - n * (n + 1) // 2 - 1
    # Within an order |m| climbs in pairs: 0, 2, 2, 4, 4, ... (n even) or 1, 1, 3, 3, ... (odd).
    m = 2 * ((p + 1) // 2) if n % 2 == 0 else 2 * (p // 2) + 1
    if m != 0 and j % 2:
        m = -m
    return n, m


def zernike(j: int, rho: np.ndarray, theta: np.ndarray) -> np.ndarray:
    """Unit-RMS Noll Zernike ``Z_j`` at polar coordinates, with no masking.

    Parameters
    ----------
    j : int
        Noll index, ``j >= 1``.
    rho : array_like
        Normalised radius; values above 1 extrapolate the polynomial.
    theta : array_like
        Azimuth in radians from +x towards +y; broadcast against ``rho``.

    Returns
    -------
    ndarray
        ``Z_j(rho, theta)``, the broadcast shape of ``rho`` and ``theta``.
    """
    n, m = noll_to_nm(j)
    rho = np.asarray(rho, dtype=float)
    theta = np.asarray(theta, dtype=float)
    k = (n - abs(m)) // 2
    # R_n^m(rho) = (-1)^k rho^|m| P_k^(|m|, 0)(1 - 2 rho^2): scipy's integer-degree Jacobi
    # recurrence stays accurate at high order, where the explicit factorial sum cancels badly.
    radial = (-1) ** k * rho ** abs(m) * eval_jacobi(k, abs(m), 0, 1 - 2 * rho**2)
    if m == 0:
        return math.sqrt(n + 1) * radial * np.ones_like(theta)
    angular = np.cos(m * theta) if m > 0 else np.sin(-m * theta)
    return math.sqrt(2 * (n + 1)) * radial * angular


def zernike_polar(
    x: np.ndarray, y: np.ndarray, radius: float, center: tuple[float, float] = (0.0, 0.0)
) -> tuple[np.ndarray, np.ndarray]:
    """Normalised polar coordinates of cartesian pupil positions.

    Parameters
    ----------
    x, y : array_like
        Positions in metres, broadcast against each other.
    radius : float
        Normalisation radius in metres (``rho = 1`` on it).
    center : tuple of float
        ``(x, y)`` of the polar origin in metres.

    Returns
    -------
    rho, theta : ndarray
        Radius over ``radius`` and azimuth in radians from +x towards +y.
    """
    require_positive(radius=radius)
    dx = np.asarray(x, dtype=float) - center[0]
    dy = np.asarray(y, dtype=float) - center[1]
    return np.hypot(dx, dy) / radius, np.arctan2(dy, dx)


def _grid_shape(x: np.ndarray, y: np.ndarray) -> tuple[int, int]:
    """Shape ``(ny, nx)`` of the 2-D grid that ``x`` and ``y`` broadcast to."""
    try:
        shape = np.broadcast_shapes(np.shape(x), np.shape(y))
    except ValueError:
        raise ValueError(
            f"x (shape {np.shape(x)}) and y (shape {np.shape(y)}) do not broadcast together"
        ) from None
    # Two 1-D vectors would broadcast to one row of points, not to a grid: demand a column y.
    if len(shape) != 2:
        raise ValueError(
            f"x (shape {np.shape(x)}) and y (shape {np.shape(y)}) must broadcast to a 2-D "
            f"(ny, nx) grid, got shape {shape}; pass x as a row and y as a column, "
            "e.g. y[:, None]"
        )
    return shape


def _check_js(js: Sequence[int]) -> list[int]:
    """``js`` as a list, checked to be valid, distinct Noll indices."""
    js = list(js)
    if not js:
        raise ValueError("js must name at least one Noll index, got an empty sequence")
    for j in js:
        noll_to_nm(j)
    if len(set(js)) != len(js):
        raise ValueError(f"js must not repeat a Noll index, got {js}")
    return js


def _check_mask(mask: np.ndarray, shape: tuple[int, int]) -> np.ndarray:
    """``mask`` as booleans broadcast to ``shape`` (nonzero is inside)."""
    mask = np.asarray(mask, dtype=bool)
    try:
        return np.broadcast_to(mask, shape)
    except ValueError:
        raise ValueError(
            f"mask shape {mask.shape} does not broadcast to the grid shape {shape}"
        ) from None


def _polar_grid(
    x: np.ndarray, y: np.ndarray, radius: float, center: tuple[float, float]
) -> tuple[tuple[int, int], np.ndarray, np.ndarray]:
    """Shape ``(ny, nx)`` of the grid ``x`` and ``y`` broadcast to, and its ``rho, theta``."""
    shape = _grid_shape(x, y)
    rho, theta = zernike_polar(x, y, radius, center)
    return shape, rho, theta


def zernike_basis(
    js: Sequence[int],
    x: np.ndarray,
    y: np.ndarray,
    radius: float,
    mask: np.ndarray | None = None,
    *,
    center: tuple[float, float] = (0.0, 0.0),
) -> np.ndarray:
    """Stack of Noll Zernikes sampled on a pupil grid.

    Parameters
    ----------
    js : sequence of int
        Noll indices, each >= 1, without repeats.
    x, y : array_like
        Pupil coordinates in metres broadcasting to a ``(ny, nx)`` grid: 2-D arrays, or ``x``
        a row (``(nx,)`` or ``(1, nx)``) and ``y`` a column (``(ny, 1)``).
    radius : float
        Normalisation radius in metres.
    mask : array_like of bool, optional
        Pixels outside it (``False``) are set to 0; ``None`` keeps every pixel.
    center : tuple of float
        ``(x, y)`` of the polynomial origin in metres.

    Returns
    -------
    ndarray, shape (len(js), ny, nx)
        ``basis[k]`` is ``Z_{js[k]}``.
    """
    js = _check_js(js)
    shape, rho, theta = _polar_grid(x, y, radius, center)
    basis = np.stack([zernike(j, rho, theta) for j in js])
    if mask is not None:
        basis *= _check_mask(mask, shape)
    return basis


def _as_mapping(coefficients: Mapping[int, float] | Sequence[float]) -> Mapping[int, float]:
    """``{j: c_j}`` from a mapping, or from a sequence whose element k is Noll j = k + 1."""
    if isinstance(coefficients, Mapping):
        return coefficients
    return {k + 1: c for k, c in enumerate(np.asarray(coefficients, dtype=float).ravel())}


def synthesize(
    coefficients: Mapping[int, float] | Sequence[float],
    x: np.ndarray,
    y: np.ndarray,
    radius: float,
    mask: np.ndarray | None = None,
    *,
    center: tuple[float, float] = (0.0, 0.0),
) -> np.ndarray:
    """Map ``sum_j c_j Z_j`` on a pupil grid, in the unit of the coefficients.

    Parameters
    ----------
    coefficients : mapping of int to float, or sequence of float
        ``{j: c_j}``, or a sequence whose element ``k`` is the coefficient of Noll ``j = k + 1``.
        Each is the RMS of its term over the unit disk (metres give a map in metres).
    x, y, radius, mask, center
        As in `zernike_basis`.

    Returns
    -------
    ndarray, shape (ny, nx)
        The summed map, 0 outside ``mask``.
    """
    terms = _as_mapping(coefficients)
    for j in terms:
        noll_to_nm(j)
    shape, rho, theta = _polar_grid(x, y, radius, center)
    # Accumulate one mode at a time so that many modes never hold a full basis in memory.
    total = np.zeros(shape)
    for j, c in terms.items():
        total += c * zernike(j, rho, theta)
    if mask is not None:
        total *= _check_mask(mask, shape)
    return total


def fit(
    wfe: np.ndarray,
    mask: np.ndarray,
    x: np.ndarray,
    y: np.ndarray,
    radius: float,
    js: Sequence[int],
    *,
    center: tuple[float, float] = (0.0, 0.0),
) -> np.ndarray:
    """Least-squares Zernike coefficients of a map over the pixels of a mask.

    Only the pixels inside ``mask`` enter the fit, so it holds for any pupil (obscured,
    segmented, partial, off-centre) and values outside the mask (NaN included) are ignored.
    On a non-circular pupil the modes are not orthogonal, so the coefficients depend on which
    ``js`` are fitted together.

    Parameters
    ----------
    wfe : array_like, shape (ny, nx)
        Map to fit, in any unit (the coefficients come out in the same unit).
    mask : array_like of bool
        Pixels to fit, broadcasting to the shape of ``wfe``.
    x, y, radius, center
        As in `zernike_basis`; the grid must have the shape of ``wfe``.
    js : sequence of int
        Noll indices to fit, without repeats.

    Returns
    -------
    ndarray, shape (len(js),)
        Coefficient of ``Z_{js[k]}`` in element ``k``.

    Raises
    ------
    ValueError
        If the mask holds fewer pixels than modes, ``wfe`` is not finite inside the mask, or
        the shapes disagree.

    Warns
    -----
    RuntimeWarning
        If the modes are linearly dependent on the mask; ``numpy.linalg.lstsq`` then returns
        its minimum-norm solution.
    """
    js = _check_js(js)
    wfe = np.asarray(wfe, dtype=float)
    shape = _grid_shape(x, y)
    if wfe.shape != shape:
        raise ValueError(f"wfe shape {wfe.shape} differs from the x, y grid shape {shape}")
    mask = _check_mask(mask, shape)
    count = int(mask.sum())
    if count < len(js):
        raise ValueError(f"mask holds {count} pixel(s), fewer than the {len(js)} modes to fit")
    values = wfe[mask]
    bad = ~np.isfinite(values)
    if bad.any():
        iy, ix = np.argwhere(mask & ~np.isfinite(wfe))[0]
        raise ValueError(
            f"wfe has {int(bad.sum())} non-finite value(s) inside the mask, first at "
            f"[y={iy}, x={ix}]"
        )
    rho, theta = zernike_polar(
        np.broadcast_to(x, shape)[mask], np.broadcast_to(y, shape)[mask], radius, center
    )
    design = np.stack([zernike(j, rho, theta) for j in js], axis=1)
    coefficients, _, rank, _ = np.linalg.lstsq(design, values, rcond=None)
    if rank < len(js):
        warnings.warn(
            f"the {len(js)} modes have rank {rank} on the {count}-pixel mask: the fit is "
            "degenerate and returns the minimum-norm coefficients",
            RuntimeWarning,
            stacklevel=2,
        )
    return coefficients
