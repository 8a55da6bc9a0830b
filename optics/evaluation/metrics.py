"""Peak-to-valley and RMS metrics of masked WFE maps, as in Table 1 of Henault 2005.

All maps are in metres and indexed ``[y, x]``; a boolean mask selects the pupil pixels the
metrics run over.  Pixels outside the mask may hold anything (NaN included) and come back NaN.
"""

from __future__ import annotations

from dataclasses import dataclass, fields

import numpy as np

from tiwfs.optics.pupil.sampling import require_positive


def _check_map(wfe: np.ndarray, mask: np.ndarray, name: str = "wfe") -> np.ndarray:
    """Validate a map and its mask; return the map as a float array."""
    wfe = np.asarray(wfe, dtype=float)
    mask = np.asarray(mask)
    if mask.dtype != bool:
        raise ValueError(f"mask must be a boolean array, got dtype {mask.dtype}")
    if wfe.shape != mask.shape:
        raise ValueError(f"{name} shape {wfe.shape} differs from mask shape {mask.shape}")
    if not mask.any():
        raise ValueError(f"mask is empty: no pixel of the {mask.shape} map is selected")
    bad = mask & ~np.isfinite(wfe)
    if bad.any():
        iy, ix = np.argwhere(bad)[0]
        raise ValueError(
            f"{name} has {int(bad.sum())} non-finite pixel(s) inside the mask, "
            f"first at [y={iy}, x={ix}]"
        )
    return wfe


def _coordinate(
    values: np.ndarray | None, shape: tuple[int, int], axis: int, name: str
) -> np.ndarray:
    """A coordinate as a full 2-D array: pixel index by default, or 1-D / 2-D user values."""
    if values is None:
        return np.indices(shape, dtype=float)[axis]
    values = np.asarray(values, dtype=float)
    if values.ndim == 1:
        length = shape[axis]
        if values.size != length:
            raise ValueError(f"{name} has {values.size} values, the map has {length} along {name}")
        return np.broadcast_to(values[:, None] if axis == 0 else values[None, :], shape)
    if values.shape != shape:
        raise ValueError(f"{name} shape {values.shape} differs from the map shape {shape}")
    return values


def _design(
    shape: tuple[int, ...],
    mask: np.ndarray,
    tilt: bool,
    x: np.ndarray | None = None,
    y: np.ndarray | None = None,
) -> np.ndarray | None:
    """The least-squares design matrix of the tilt fit over the mask (piston and the two
    centred coordinates), or ``None`` for piston alone."""
    if not tilt:
        return None
    columns = [np.ones(int(mask.sum()))]
    for name, axis, values in (("x", 1, x), ("y", 0, y)):
        coordinate = _coordinate(values, shape, axis, name)[mask]
        if not np.isfinite(coordinate).all():
            raise ValueError(f"{name} has non-finite values inside the mask")
        # Centring keeps the design matrix well conditioned for metre-sized offsets.
        columns.append(coordinate - coordinate.mean())
    return np.column_stack(columns)


def _fit_residuals(values: np.ndarray, design: np.ndarray | None) -> np.ndarray:
    """``values`` (pixels inside the mask, one column per map) minus their least-squares fit:
    the mean for piston alone, else the ``design`` fit of every column in one solve."""
    if design is None:
        return values - values.mean(axis=0)
    # lstsq returns the orthogonal projection residual even for a rank-deficient mask
    # (e.g. a single row of pixels), so no special case is needed.
    coefficients, *_ = np.linalg.lstsq(design, values, rcond=None)
    return values - design @ coefficients


def _residual(
    wfe: np.ndarray,
    mask: np.ndarray,
    tilt: bool,
    x: np.ndarray | None = None,
    y: np.ndarray | None = None,
) -> np.ndarray:
    """Map minus its least-squares piston (and tilt) fit over the mask, NaN outside."""
    residual = np.full(wfe.shape, np.nan)
    residual[mask] = _fit_residuals(wfe[mask], _design(wfe.shape, mask, tilt, x, y))
    return residual


def remove_piston(wfe: np.ndarray, mask: np.ndarray) -> np.ndarray:
    """Subtract the mean over the mask.

    Parameters
    ----------
    wfe : ndarray
        WFE map in metres.
    mask : ndarray of bool
        Pupil pixels, same shape as ``wfe``.

    Returns
    -------
    ndarray
        Piston-free map, NaN outside the mask.

    Raises
    ------
    ValueError
        If the mask is empty or not boolean, the shapes differ, or ``wfe`` is not finite
        inside the mask.
    """
    return _residual(_check_map(wfe, mask), mask, tilt=False)


def remove_tilt(
    wfe: np.ndarray,
    mask: np.ndarray,
    x: np.ndarray | None = None,
    y: np.ndarray | None = None,
) -> np.ndarray:
    """Subtract the least-squares piston + x tilt + y tilt fit over the mask.

    Parameters
    ----------
    wfe, mask : ndarray
        As for :func:`remove_piston`.
    x, y : ndarray, optional
        Coordinates along columns and rows: 1-D (one value per column / row, e.g. from
        ``WfeMap.coordinates()``) or 2-D of the map's shape.  Default: pixel indices.  Only
        their linear dependence on position matters, so any uniform grid gives the same result.

    Returns
    -------
    ndarray
        Residual map, NaN outside the mask.

    Raises
    ------
    ValueError
        As :func:`remove_piston`, or if ``x`` / ``y`` do not match the map.
    """
    return _residual(_check_map(wfe, mask), mask, tilt=True, x=x, y=y)


def ptv(wfe: np.ndarray, mask: np.ndarray) -> float:
    """Peak-to-valley of ``wfe`` over the mask (metres)."""
    values = _check_map(wfe, mask)[mask]
    return float(values.max() - values.min())


def rms(wfe: np.ndarray, mask: np.ndarray) -> float:
    """RMS of ``wfe`` about its mean over the mask, i.e. with piston removed (metres)."""
    return float(_check_map(wfe, mask)[mask].std())


@dataclass(frozen=True)
class Comparison:
    """PTV and RMS of a reference map, a retrieved map and their difference (metres)."""

    reference_ptv: float
    reference_rms: float
    retrieved_ptv: float
    retrieved_rms: float
    difference_ptv: float
    difference_rms: float

    @property
    def ratio_ptv(self) -> float:
        """Difference PTV over reference PTV, percent (NaN for a flat reference)."""
        return _percent(self.difference_ptv, self.reference_ptv)

    @property
    def ratio_rms(self) -> float:
        """Difference RMS over reference RMS, percent (NaN for a flat reference)."""
        return _percent(self.difference_rms, self.reference_rms)

    def in_waves(self, wavelength: float) -> dict[str, float]:
        """All six metrics in waves of ``wavelength`` (metres), plus both ratios in percent."""
        require_positive(wavelength=wavelength)
        waves = {f.name: getattr(self, f.name) / wavelength for f in fields(self)}
        waves["ratio_ptv_percent"] = self.ratio_ptv
        waves["ratio_rms_percent"] = self.ratio_rms
        return waves


def _percent(numerator: float, denominator: float) -> float:
    """``100 * numerator / denominator``, NaN when the denominator is zero."""
    return 100.0 * numerator / denominator if denominator else float("nan")


def compare(
    reference: np.ndarray,
    retrieved: np.ndarray,
    mask: np.ndarray,
    remove_tilt: bool = False,
) -> Comparison:
    """Table 1 metrics of a retrieved map against its reference.

    Parameters
    ----------
    reference, retrieved : ndarray
        True and retrieved WFE maps in metres, same shape.
    mask : ndarray of bool
        Pixels compared.
    remove_tilt : bool
        Also remove the least-squares x/y tilt (pixel coordinates) from the three maps;
        piston is always removed.

    Returns
    -------
    Comparison
        Metrics of the reference, the retrieved map and ``retrieved - reference``.

    Raises
    ------
    ValueError
        If the mask is empty or not boolean, the shapes differ, or either map is not finite
        inside the mask.
    """
    reference = _check_map(reference, mask, "reference")
    retrieved = _check_map(retrieved, mask, "retrieved")
    inside = np.column_stack((reference[mask], retrieved[mask]))
    inside = np.column_stack((inside, inside[:, 1] - inside[:, 0]))
    # The three maps' fits in one solve (a Monte Carlo trial compares two masks per layout).
    residuals = _fit_residuals(inside, _design(reference.shape, mask, remove_tilt))
    metrics = {}
    for name, values in zip(("reference", "retrieved", "difference"), residuals.T, strict=True):
        metrics[f"{name}_ptv"] = float(values.max() - values.min())
        metrics[f"{name}_rms"] = float(values.std())
    return Comparison(**metrics)
