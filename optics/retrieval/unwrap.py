"""Mask-aware 2-D phase unwrapping of a wrapped phase map.

A wrapped map ``phase``, shape ``(M, N)``, holds the phase modulo ``2 pi`` in radians, values
in ``(-pi, pi]``, indexed ``[y, x]``, over a boolean ``mask`` of the same shape (``True`` =
valid pixel; at least one).  The mask may be a disk, an annulus cut by spiders or a segmented
pupil, so it can fall apart into several disconnected regions.

Conventions shared by every unwrapper here:

* Regions are the 4-connected components of the mask: two valid pixels belong to the same
  region when a chain of valid pixels, each a horizontal or vertical neighbour of the next,
  links them.  Nothing in a wrapped map relates one region's level to another's, so **separate
  regions are ambiguous by independent multiples of 2 pi**; each is unwrapped on its own.
* Within a region the unwrapped map is fixed up to one ``2 pi k``; ``k`` is chosen so that the
  region's mean lies in ``(-pi, pi]``, which keeps the region as close as possible to the
  absolute level of its wrapped values (a map that needs no unwrapping comes back unchanged).
  A mean that falls on an odd multiple of ``pi`` may land on either end, to rounding.
* Pixels outside the mask are NaN in every returned map; pixels inside it are finite.
  Outside the mask the input phase is ignored and may be NaN.

Both algorithms are exact (up to that constant) when the true phase changes by less than
``pi`` between every pair of neighbouring valid pixels; they differ when it does not (noise,
undersampling), where the quality-guided path confines errors locally and least squares
spreads them smoothly.
"""

from __future__ import annotations

import warnings

import numpy as np
import scipy.fft
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import connected_components
from skimage.restoration import unwrap_phase

from tiwfs.optics.retrieval.unwrap_methods import UNWRAP_METHODS as METHODS

TWO_PI = 2.0 * np.pi

# skimage breaks ties between equally (un)reliable pixels with a random draw; a fixed seed
# makes the unwrapping path, hence the result on non-unwrappable (noisy) maps, reproducible.
_SKIMAGE_SEED = 0
# np.angle returns exactly +-pi at the interval ends; this slack only absorbs rounding in
# maps wrapped by other formulas.
_RANGE_SLACK = 1e-12


def wrap_phase(values: np.ndarray) -> np.ndarray:
    """Wrap ``values`` (radians) into ``[-pi, pi)``."""
    return (np.asarray(values, dtype=float) + np.pi) % TWO_PI - np.pi


def _check_phase_and_mask(phase: np.ndarray, mask: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Validate a wrapped phase map and its mask; return them as float and bool arrays."""
    phase = np.asarray(phase, dtype=float)
    mask = np.asarray(mask)
    if phase.ndim != 2:
        raise ValueError(f"phase must be a 2-D array, got shape {phase.shape}")
    if mask.dtype != bool:
        raise ValueError(f"mask must be a boolean array, got dtype {mask.dtype}")
    if mask.shape != phase.shape:
        raise ValueError(f"mask shape {mask.shape} does not match phase shape {phase.shape}")
    if not mask.any():
        raise ValueError(f"mask is empty: no True pixel in its {mask.shape} pixels")
    inside = phase[mask]
    if not np.isfinite(inside).all():
        raise ValueError(
            f"phase has {int((~np.isfinite(inside)).sum())} non-finite value(s) inside the mask"
        )
    peak = float(np.abs(inside).max())
    if peak > np.pi * (1.0 + _RANGE_SLACK):
        raise ValueError(
            f"phase must be wrapped to (-pi, pi], got max |phase| = {peak:.6g} > pi inside the "
            "mask; wrap it first, e.g. np.angle(np.exp(1j * phase))"
        )
    return phase, mask


def _bounding_box(mask: np.ndarray) -> tuple[slice, slice]:
    """Smallest ``[y, x]`` slices containing every True pixel of a non-empty ``mask``."""
    rows = np.flatnonzero(mask.any(axis=1))
    cols = np.flatnonzero(mask.any(axis=0))
    return slice(rows[0], rows[-1] + 1), slice(cols[0], cols[-1] + 1)


def _label_regions(valid: np.ndarray, link_x: np.ndarray, link_y: np.ndarray) -> np.ndarray:
    """Region labels ``0 .. n-1`` of the ``valid`` pixels, in ``valid[valid]`` order.

    Pixels are joined by ``link_x`` (``[y, x]`` to ``[y, x+1]``) and ``link_y`` (``[y, x]`` to
    ``[y+1, x]``) links; a valid pixel without links is a region of its own.
    """
    index = np.arange(valid.size).reshape(valid.shape)
    start = np.concatenate([index[:, :-1][link_x], index[:-1, :][link_y]])
    stop = np.concatenate([index[:, 1:][link_x], index[1:, :][link_y]])
    graph = coo_matrix((np.ones(start.size), (start, stop)), shape=(index.size, index.size))
    _, labels = connected_components(graph, directed=False)
    # Invalid pixels are singleton components too; renumber so that labels are compact.
    return np.unique(labels.reshape(valid.shape)[valid], return_inverse=True)[1]


def _mask_links(mask: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Horizontal and vertical links between neighbouring valid pixels."""
    return mask[:, 1:] & mask[:, :-1], mask[1:, :] & mask[:-1, :]


def _region_sums(values: np.ndarray, labels: np.ndarray) -> np.ndarray:
    """Sum of ``values`` per region, ``labels`` being the compact labels of the same pixels."""
    return np.bincount(labels, weights=values)


def _set_region_levels(values: np.ndarray, labels: np.ndarray) -> np.ndarray:
    """Shift each region by the ``2 pi k`` that puts its mean in ``(-pi, pi]``."""
    means = _region_sums(values, labels) / np.bincount(labels)
    k = np.ceil((means - np.pi) / TWO_PI)
    return values - TWO_PI * k[labels]


def _embed(values: np.ndarray, mask: np.ndarray, box: tuple[slice, slice]) -> np.ndarray:
    """Full-size map holding ``values`` (the cropped mask's pixels) and NaN elsewhere."""
    out = np.full(mask.shape, np.nan)
    out[box][mask[box]] = values
    return out


def has_phase_jumps(phase: np.ndarray, mask: np.ndarray) -> bool:
    """Whether a wrapped phase map contains 2 pi jumps inside its mask.

    The criterion: some pair of horizontally or vertically neighbouring valid pixels differs
    by more than ``pi`` in absolute value.  When the true phase changes by less than ``pi``
    between neighbours (the condition for unwrapping to be possible at all) this happens
    exactly where the map was wrapped.  Jumps across masked pixels are not seen, which is
    consistent with separate regions being unwrapped independently.

    Parameters
    ----------
    phase, mask : ndarray, shape (M, N)
        The wrapped map to test and its valid pixels (module docstring).

    Returns
    -------
    bool
        True when at least one neighbouring valid pair differs by more than ``pi``.

    Raises
    ------
    ValueError
        If ``phase`` is not 2-D, ``mask`` is not boolean, the shapes differ, the mask is
        empty, or ``phase`` is non-finite or outside ``[-pi, pi]`` inside the mask.
    """
    phase, mask = _check_phase_and_mask(phase, mask)
    link_x, link_y = _mask_links(mask)
    jump_x = np.abs(np.diff(phase, axis=1))[link_x] > np.pi
    jump_y = np.abs(np.diff(phase, axis=0))[link_y] > np.pi
    return bool(jump_x.any() or jump_y.any())


def unwrap_quality(phase: np.ndarray, mask: np.ndarray) -> np.ndarray:
    """Quality-guided unwrapping by reliability sorting (Herraez et al. 2002).

    Wraps :func:`skimage.restoration.unwrap_phase`, given a masked array: masked pixels are
    neither changed nor used to guide their neighbours, and only links between two valid
    neighbours are followed, so each 4-connected region of the mask is unwrapped on its own
    with an arbitrary ``2 pi`` offset.  That offset is then replaced by the module's level
    convention (region mean in ``(-pi, pi]``).

    Parameters
    ----------
    phase, mask : ndarray, shape (M, N)
        The wrapped map to unwrap by the quality-guided path and its valid pixels (module
        docstring).

    Returns
    -------
    ndarray, shape (M, N)
        Unwrapped phase in radians, NaN outside ``mask``.  Separate regions are ambiguous by
        independent multiples of ``2 pi``.

    Raises
    ------
    ValueError
        On invalid ``phase`` or ``mask`` (see :func:`has_phase_jumps`).
    """
    phase, mask = _check_phase_and_mask(phase, mask)
    box = _bounding_box(mask)
    valid = mask[box]
    # One masked pixel of padding keeps skimage off length-1 axes (which it warns about) for
    # single-row or single-column masks; it changes nothing else since it is masked.
    data = np.pad(np.where(valid, phase[box], 0.0), 1)
    hidden = np.pad(~valid, 1, constant_values=True)
    unwrapped = unwrap_phase(np.ma.array(data, mask=hidden), rng=_SKIMAGE_SEED)
    values = np.ma.getdata(unwrapped)[1:-1, 1:-1][valid]
    labels = _label_regions(valid, *_mask_links(valid))
    return _embed(_set_region_levels(values, labels), mask, box)


def _neg_divergence(flux_x: np.ndarray, flux_y: np.ndarray) -> np.ndarray:
    """``D^T f`` for the forward-difference gradient ``D``: minus the divergence of ``f``.

    ``flux_x`` has shape ``(M, N-1)`` and ``flux_y`` ``(M-1, N)``; the result ``(M, N)``.
    Fluxes beyond the grid are zero, which is the Neumann boundary condition.
    """
    out = np.zeros((flux_y.shape[0] + 1, flux_x.shape[1] + 1))
    out[:, 1:] += flux_x
    out[:, :-1] -= flux_x
    out[1:, :] += flux_y
    out[:-1, :] -= flux_y
    return out


def _poisson_neumann(rho: np.ndarray) -> np.ndarray:
    """Zero-mean solution of the unweighted Neumann Poisson problem ``laplacian(phi) = rho``.

    The 5-point Laplacian with reflecting boundaries is diagonalised by the type-2 DCT, with
    eigenvalues ``2 cos(pi k / M) + 2 cos(pi l / N) - 4``.  The ``(0, 0)`` eigenvalue is zero
    (constants); its coefficient is set to zero, i.e. this is the pseudo-inverse.
    """
    m, n = rho.shape
    eigen = (
        2.0 * np.cos(np.pi * np.arange(m) / m)[:, None]
        + 2.0 * np.cos(np.pi * np.arange(n) / n)[None, :]
        - 4.0
    )
    eigen[0, 0] = 1.0
    coeffs = scipy.fft.dctn(rho, type=2, norm="ortho") / eigen
    coeffs[0, 0] = 0.0
    return scipy.fft.idctn(coeffs, type=2, norm="ortho")


def _solve_weighted(
    rhs: np.ndarray, wx: np.ndarray, wy: np.ndarray, tol: float, max_iter: int
) -> np.ndarray:
    """Solve ``D^T W D phi = rhs`` by conjugate gradient preconditioned with the DCT solver.

    ``D^T W D`` is symmetric positive semi-definite (one null vector per connected region)
    and ``rhs`` lies in its range, so CG converges to a solution defined up to per-region
    constants.  The preconditioner ``(D^T D)^+`` is the unweighted problem on the full
    rectangle, solved in O(MN log MN) by :func:`_poisson_neumann` (Ghiglia & Romero 1994).
    The problem is zero-padded to DCT-friendly sizes: padded pixels have no links, so they
    change neither the equations nor the solution, while a prime side length would make
    every DCT several times slower.
    """
    rhs_norm = np.linalg.norm(rhs)
    if rhs_norm == 0.0:
        # Zero wrapped gradients on every weighted link: the regions are flat.
        return np.zeros_like(rhs)
    size = rhs.shape
    padding = [(0, scipy.fft.next_fast_len(m, real=True) - m) for m in size]
    rhs, wx, wy = (np.pad(a, padding) for a in (rhs, wx, wy))

    def apply(phi: np.ndarray) -> np.ndarray:
        return _neg_divergence(wx * np.diff(phi, axis=1), wy * np.diff(phi, axis=0))

    def precondition(residual: np.ndarray) -> np.ndarray:
        # D^T D = -laplacian, hence the sign.
        return _poisson_neumann(-residual)

    solution = np.zeros_like(rhs)
    residual = rhs.copy()
    z = precondition(residual)
    direction = z.copy()
    rz = np.vdot(residual, z)
    for _ in range(max_iter):
        a_dir = apply(direction)
        step = rz / np.vdot(direction, a_dir)
        solution += step * direction
        residual -= step * a_dir
        if np.linalg.norm(residual) <= tol * rhs_norm:
            return solution[: size[0], : size[1]]
        z = precondition(residual)
        rz_next = np.vdot(residual, z)
        direction = z + (rz_next / rz) * direction
        rz = rz_next
    warnings.warn(
        f"least-squares unwrapping: conjugate gradient did not reach tol={tol:g} in "
        f"max_iter={max_iter} iterations (relative residual "
        f"{np.linalg.norm(residual) / rhs_norm:.3g}); the congruence step still applies",
        RuntimeWarning,
        stacklevel=4,  # the caller of unwrap_least_squares
    )
    return solution[: size[0], : size[1]]


def _check_weights(weights: np.ndarray, mask: np.ndarray) -> np.ndarray:
    """Validate per-pixel weights; return them as floats, zero outside ``mask``."""
    weights = np.asarray(weights, dtype=float)
    if weights.shape != mask.shape:
        raise ValueError(f"weights shape {weights.shape} does not match phase shape {mask.shape}")
    inside = weights[mask]
    if not (np.isfinite(inside).all() and (inside >= 0).all()):
        raise ValueError(
            f"weights must be finite and >= 0 inside the mask, got min {inside.min()!r}"
        )
    if not (inside > 0).any():
        raise ValueError("weights are all zero inside the mask; at least one must be > 0")
    return np.where(mask, weights, 0.0)


def unwrap_least_squares(
    phase: np.ndarray,
    mask: np.ndarray,
    weights: np.ndarray | None = None,
    tol: float = 1e-8,
    max_iter: int = 200,
) -> np.ndarray:
    """Weighted least-squares unwrapping (Ghiglia & Romero 1994), made congruent.

    Finds ``phi`` minimising ``sum U (dphi/dx - gx)^2 + sum V (dphi/dy - gy)^2`` where
    ``gx, gy`` are the wrapped forward differences of ``phase`` and the link weights are
    ``U = min(w[y, x], w[y, x+1])^2`` (likewise ``V`` along y) from per-pixel weights ``w``,
    zero outside the mask so no gradient crossing the mask boundary counts.  The normal
    equations are solved by conjugate gradient preconditioned with the unweighted DCT Poisson
    solver; with uniform weights on a full rectangle one DCT solve is exact and is used alone.

    The least-squares map is only approximately congruent with the data, so each region is
    first shifted by its circular-mean offset to the data, then snapped to the congruent
    map ``phase + 2 pi round((phi - phase) / 2 pi)`` (the same as ``phi + wrap(phase -
    phi)``), which re-wraps exactly to ``phase``.  Aligning first keeps the rounding away from
    half-integers, where CG residuals would make it flip between neighbours.

    Parameters
    ----------
    phase, mask : ndarray, shape (M, N)
        The wrapped map to unwrap by least squares and its valid pixels (module docstring).
    weights : ndarray, shape (M, N), optional
        Per-pixel reliability ``>= 0`` (e.g. fringe modulation), ignored outside ``mask``;
        default 1 everywhere.  Zero weights can split a region further: each group of pixels
        linked by non-zero weights gets its own level, pixels with no such link keep their
        wrapped value.
    tol : float
        Stop when the residual norm falls below ``tol`` times the right-hand side's; > 0.
    max_iter : int
        Maximum number of conjugate-gradient iterations, >= 1.  Running out issues a
        ``RuntimeWarning``.

    Returns
    -------
    ndarray, shape (M, N)
        Unwrapped phase in radians, NaN outside ``mask``, congruent with ``phase``; each
        region's mean lies in ``(-pi, pi]``.

    Raises
    ------
    ValueError
        On invalid ``phase``, ``mask`` (see :func:`has_phase_jumps`), ``weights``, ``tol`` or
        ``max_iter``.
    """
    phase, mask = _check_phase_and_mask(phase, mask)
    if not (np.isfinite(tol) and tol > 0):
        raise ValueError(f"tol must be a finite number > 0, got {tol!r}")
    if not (isinstance(max_iter, (int, np.integer)) and max_iter >= 1):
        raise ValueError(f"max_iter must be an integer >= 1, got {max_iter!r}")
    pixel_weights = mask.astype(float) if weights is None else _check_weights(weights, mask)

    box = _bounding_box(mask)
    valid = mask[box]
    wrapped = np.where(valid, phase[box], 0.0)
    wx, wy = _link_weights(pixel_weights[box])
    solution = _least_squares_phase(wrapped, wx, wy, tol, max_iter)
    labels = _label_regions(valid, wx > 0, wy > 0)
    congruent = _congruent(solution[valid], wrapped[valid], labels)
    return _embed(_set_region_levels(congruent, labels), mask, box)


def _link_weights(pixel_weights: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Link weights ``U = min(w[y, x], w[y, x+1])^2`` along x and ``V`` likewise along y."""
    wx = np.minimum(pixel_weights[:, 1:], pixel_weights[:, :-1]) ** 2
    wy = np.minimum(pixel_weights[1:, :], pixel_weights[:-1, :]) ** 2
    return wx, wy


def _least_squares_phase(
    wrapped: np.ndarray, wx: np.ndarray, wy: np.ndarray, tol: float, max_iter: int
) -> np.ndarray:
    """The phase whose forward differences best fit the wrapped ones, under link weights."""
    rhs = _neg_divergence(
        wx * wrap_phase(np.diff(wrapped, axis=1)), wy * wrap_phase(np.diff(wrapped, axis=0))
    )
    link_weights = np.concatenate([wx.ravel(), wy.ravel()])
    if link_weights.size and link_weights.min() == link_weights.max() > 0:
        # Uniform weights on a full rectangle: D^T W D is c * D^T D, which the DCT inverts.
        return _poisson_neumann(-rhs / link_weights[0])
    return _solve_weighted(rhs, wx, wy, tol, max_iter)


def _congruent(solution: np.ndarray, data: np.ndarray, labels: np.ndarray) -> np.ndarray:
    """``solution`` aligned per region on ``data`` by circular mean, then snapped to it.

    The result differs from the wrapped ``data`` by whole multiples of ``2 pi`` only.
    """
    offset = wrap_phase(data - solution)
    shift = np.angle(
        _region_sums(np.cos(offset), labels) + 1j * _region_sums(np.sin(offset), labels)
    )
    aligned = solution + shift[labels]
    return data + TWO_PI * np.round((aligned - data) / TWO_PI)


def unwrap(phase: np.ndarray, mask: np.ndarray, method: str = "auto") -> tuple[np.ndarray, str]:
    """Unwrap a wrapped phase map with the chosen method.

    Parameters
    ----------
    phase, mask : ndarray, shape (M, N)
        The wrapped map and its valid pixels (module docstring).
    method : {"auto", "quality", "least-squares", "none"}
        ``"quality"``: :func:`unwrap_quality`; ``"least-squares"``:
        :func:`unwrap_least_squares`; ``"none"``: return ``phase`` as is; ``"auto"``:
        ``"quality"`` when :func:`has_phase_jumps`, otherwise ``"none"``.

    Returns
    -------
    unwrapped : ndarray, shape (M, N)
        Unwrapped phase in radians, NaN outside ``mask``.  With ``"none"`` the values inside
        the mask are those of ``phase``, unchanged.
    method_used : str
        ``"none"``, ``"quality"`` or ``"least-squares"``.

    Raises
    ------
    ValueError
        On an unknown ``method`` or invalid ``phase`` or ``mask``.
    """
    if method not in METHODS:
        raise ValueError(f"unknown method {method!r}; expected one of {', '.join(METHODS)}")
    phase, mask = _check_phase_and_mask(phase, mask)
    if method == "auto":
        method = "quality" if has_phase_jumps(phase, mask) else "none"
    if method == "quality":
        return unwrap_quality(phase, mask), method
    if method == "least-squares":
        return unwrap_least_squares(phase, mask), method
    return np.where(mask, phase, np.nan), method
