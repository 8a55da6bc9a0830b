r"""Shack-Hartmann centroiding: spot positions from a detector frame, and the slopes they give.

Method: **thresholded, windowed centre of gravity.**  Each lenslet's ``n_w x n_w`` pixels
are its own; inside them the signal is ``max(e - t * max(e), 0)``, ``e`` the calibrated
electrons (bias, gain, nonlinearity and dark charge removed) and ``t`` the threshold fraction
(default 5 %); optionally only a ``(2 h + 1)``-pixel square centred on the brightest pixel
counts (``window = h``; the comparison uses ``h = 3``, +-1.75 ``lambda f / d`` at Nyquist).
The spot is the centre of gravity of what is left.  The threshold and the window keep the
noise of the empty pixels out, which would otherwise pull every centroid towards the window
centre; both leave a symmetric spot's centre where it is, but on a spot of 2 pixels per
``lambda f / d`` the threshold makes the centroid "pixel-lock" by up to 0.014 ``lambda f / d``
(measured; tests/optics/sensors/test_shack_hartmann.py).

A spot shift ``Delta`` (m, at the detector) is the lenslet-plane OPD slope times ``f``, and
the pupil-plane slope is that over ``M`` (:mod:`tiwfs.optics.sensors.shack_hartmann`)::

    s = Delta / (f M)

A lenslet whose window holds no signal above the threshold gives NaN slopes and is left out
of the reconstruction.  Nothing here imports the forward model.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from tiwfs.optics.sensors.shack_hartmann import LensletGeometry


@dataclass(frozen=True, eq=False)
class Slopes:
    """Mean OPD slopes over each lenslet, in the pupil (m per m, i.e. radians of tilt).

    Attributes
    ----------
    x, y : ndarray, shape (N, N)
        ``dW/dx`` and ``dW/dy``; NaN where the lenslet is unused or dark.
    used : ndarray of bool, shape (N, N)
        Lenslets with a measured slope (valid by illumination and not dark).
    """

    x: np.ndarray
    y: np.ndarray
    used: np.ndarray


def check_centroid_rule(
    threshold: float, window: int | None, pixels: int, separator: str = " "
) -> None:
    """Raise ``ValueError`` unless ``threshold`` lies in ``[0, 1)`` and ``window`` is None or
    in ``[1, pixels]``; the messages name them ``centroid{separator}threshold`` and
    ``centroid{separator}window`` (a caller's own parameter names)."""
    if not 0 <= threshold < 1:
        raise ValueError(f"centroid{separator}threshold must lie in [0, 1), got {threshold!r}")
    if window is not None and (isinstance(window, bool) or not 1 <= window <= pixels):
        raise ValueError(
            f"centroid{separator}window must be None or in [1, {pixels}] pixels, got {window!r}"
        )


def centroid_offsets(
    geometry: LensletGeometry,
    electrons: np.ndarray,
    threshold: float = 0.05,
    window: int | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """Thresholded centre of gravity of every lenslet's pixels, in pixels from its axis.

    Parameters
    ----------
    geometry : LensletGeometry
        The lenslets (their pixel footprints).
    electrons : ndarray, shape (N n_w, N n_w)
        Calibrated frame, e-.
    threshold : float
        Fraction of each window's peak subtracted before the centre of gravity, in ``[0, 1)``.
    window : int or None
        Half-width (pixels) of a square window centred on each lenslet's brightest pixel, cut
        to the lenslet's own pixels; None uses all of them.  A small window keeps most empty,
        noisy pixels out of a faint spot's centroid.

    Returns
    -------
    dx, dy : ndarray, shape (N, N)
        Spot offsets in pixels (``x`` along columns, ``y`` along rows); NaN where the window
        has no signal above the threshold.
    """
    count, pixels = geometry.array.subapertures, geometry.array.pixels
    check_centroid_rule(threshold, window, pixels)
    electrons = np.asarray(electrons, dtype=float)
    if electrons.shape != (count * pixels,) * 2:
        raise ValueError(
            f"frame shape {electrons.shape} differs from the lenslet detector "
            f"({count * pixels}, {count * pixels})"
        )
    windows = electrons.reshape(count, pixels, count, pixels).transpose(0, 2, 1, 3)
    peak = windows.max(axis=(2, 3), keepdims=True)
    signal = np.clip(windows - threshold * np.maximum(peak, 0.0), 0.0, None)
    index = np.arange(pixels)
    if window is not None:
        brightest = np.argmax(windows.reshape(count, count, -1), axis=2)
        row, col = np.divmod(brightest, pixels)
        near_row = np.abs(index[None, None, :] - row[..., None]) <= window
        near_col = np.abs(index[None, None, :] - col[..., None]) <= window
        signal = signal * (near_row[..., :, None] & near_col[..., None, :])
    total = signal.sum(axis=(2, 3))
    position = index - (pixels - 1) / 2
    with np.errstate(invalid="ignore", divide="ignore"):
        dx = (signal.sum(axis=2) @ position) / total
        dy = (signal.sum(axis=3) @ position) / total
    dark = ~(total > 0)
    dx[dark] = np.nan
    dy[dark] = np.nan
    return dx, dy


def slopes_from_offsets(geometry: LensletGeometry, dx: np.ndarray, dy: np.ndarray) -> Slopes:
    """Pupil OPD slopes of the valid lenslets from spot offsets in pixels (module text)."""
    scale = geometry.array.pixel_pitch / (geometry.array.focal_length * geometry.magnification)
    used = geometry.valid & np.isfinite(dx) & np.isfinite(dy)
    sx = np.where(used, dx * scale, np.nan)
    sy = np.where(used, dy * scale, np.nan)
    return Slopes(sx, sy, used)


def measure_slopes(
    geometry: LensletGeometry,
    electrons: np.ndarray,
    threshold: float = 0.05,
    window: int | None = None,
) -> Slopes:
    """Pupil OPD slopes of the valid lenslets from a calibrated frame (see the module text)."""
    offsets = centroid_offsets(geometry, electrons, threshold, window)
    return slopes_from_offsets(geometry, *offsets)
