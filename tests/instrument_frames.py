"""Frames the deconvolution's model did not make: continuous pupils seen by a finite detector.

Test helper, evaluation side only.  Nothing here uses the solver's operator, the library's
apertures or its propagators: each pupil is a continuous disk whose pixel transmissions are
area fractions integrated on a fine sub-grid (:func:`area_fraction`), and the focal field
is a matrix Fourier transform written out below, so that a frame carries none of the
retriever's discretisation.  Three kinds of frame:

- ``"binned"``: the pupil drawn on a grid ``fine`` times finer than the retrieval grid, its
  field averaged over each retrieval pixel, then a periodic FFT of the retrieval size;
- ``"finite"``: the fine pupil's field propagated by MFT onto a detector of ``n`` pixels, a
  ``fine``-th of its FFT field (the wings fall off the detector, none wrap round), with the
  optical axis anywhere between pixels;
- either with a reference hole scaled by ``reference_scale`` and shifted by
  ``reference_shift`` retrieval pixels from its nominal place.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from tiwfs.optics.pupil.zernike import synthesize

#: The Zernike mix (Noll index: waves RMS) the instrument tests' frames carry: defocus,
#: astigmatism, coma and spherical aberration, 0.21 waves RMS in all.
TERMS = {4: 0.10, 5: 0.15, 7: 0.08, 11: 0.05}

#: Sub-samples per fine pixel and axis for the area fractions: 1/(2 x 24^2) worst-case error.
SUBSAMPLES = 24


def zernike_opd(
    terms: dict[int, float], wavelength: float, radius: float
) -> Callable[[np.ndarray, np.ndarray], np.ndarray]:
    """The OPD (m) of ``terms`` (Noll index: waves RMS at ``wavelength``) over the disk of
    ``radius`` (m), as a function of the pupil coordinates ``(x, y)`` (m)."""
    coefficients = {j: v * wavelength for j, v in terms.items()}

    def opd(x: np.ndarray, y: np.ndarray) -> np.ndarray:
        return synthesize(coefficients, x, y, radius)

    return opd


def area_fraction(
    x: np.ndarray, y: np.ndarray, center: tuple[float, float], radius: float, pixel: float
) -> np.ndarray:
    """Fraction of each square pixel (centres ``x`` along columns, ``y`` along rows, side
    ``pixel``) inside a disk, by :data:`SUBSAMPLES` x :data:`SUBSAMPLES` point sampling;
    pixels wholly inside or outside are not sub-sampled."""
    dx = x[None, :] - center[0]
    dy = y[:, None] - center[1]
    distance = np.hypot(dx, dy)
    half_diagonal = pixel / np.sqrt(2)
    fraction = (distance <= radius - half_diagonal).astype(float)
    edge = np.abs(distance - radius) < half_diagonal
    rows, cols = np.nonzero(edge)
    offsets = ((np.arange(SUBSAMPLES) + 0.5) / SUBSAMPLES - 0.5) * pixel
    sx = dx[0, cols][:, None, None] + offsets[None, None, :]
    sy = dy[rows, 0][:, None, None] + offsets[None, :, None]
    fraction[rows, cols] = np.mean(sx**2 + sy**2 <= radius**2, axis=(1, 2))
    return fraction


def _fine_arm(center, radius, opd, pixel, fine, wavelength):
    """One arm's field on the fine grid over its bounding box, and the box's fine indices."""
    step = pixel / fine
    reach = radius + 2 * step
    index_x = np.arange(np.floor((center[0] - reach) / step), np.ceil((center[0] + reach) / step))
    index_y = np.arange(np.floor((center[1] - reach) / step), np.ceil((center[1] + reach) / step))
    x, y = index_x * step, index_y * step
    amplitude = area_fraction(x, y, center, radius, step)
    phase = np.zeros_like(amplitude)
    if opd is not None:
        phase = 2 * np.pi / wavelength * opd(x[None, :] - center[0], y[:, None] - center[1])
    return amplitude * np.exp(1j * phase), index_y.astype(int), index_x.astype(int)


def instrument_frame(
    geometry,
    sampling,
    opd,
    kind: str = "binned",
    fine: int = 3,
    optical_axis: tuple[float, float] | None = None,
    reference_scale: float = 1.0,
    reference_shift: tuple[float, float] = (0.0, 0.0),
) -> np.ndarray:
    """A noiseless frame of the two-arm pupil (main disk ``R`` at the origin with WFE ``opd``
    (m, a function of coordinates), flat reference disk ``r`` at ``B``).

    Parameters
    ----------
    geometry, sampling
        The retriever's geometry and sampling (the pupil pixel sets the retrieval grid).
    opd : callable
        Main-arm WFE (m) of pupil coordinates (m).
    kind : {"binned", "finite"}
        See the module docstring.
    fine : int
        Fine pupil samples per retrieval pixel and axis.
    optical_axis : tuple of float, optional
        0-based ``(y, x)`` detector position of the optical axis; default ``(n/2, n/2)``.
    reference_scale, reference_shift
        The true reference hole's radius over the nominal, and its centre's offset
        ``(x, y)`` in retrieval pixels.
    """
    n, pixel, wavelength = sampling.n, sampling.pupil_pixel, sampling.wavelength
    bx, by = geometry.baseline_vector
    arms = [
        _fine_arm((0.0, 0.0), geometry.pupil_radius, opd, pixel, fine, wavelength),
        _fine_arm(
            (bx + reference_shift[0] * pixel, by + reference_shift[1] * pixel),
            geometry.reference_radius * reference_scale,
            None,
            pixel,
            fine,
            wavelength,
        ),
    ]
    if kind == "binned":
        return _binned_frame(arms, n, fine)
    if kind == "finite":
        axis = (n / 2, n / 2) if optical_axis is None else optical_axis
        return _finite_frame(arms, n, fine, axis)
    raise ValueError(f"kind must be 'binned' or 'finite', got {kind!r}")


def _binned_frame(arms, n, fine):
    """Average each arm's fine field over the retrieval pixels, then a periodic FFT."""
    if fine % 2 == 0:
        raise ValueError("binned frames need an odd fine factor (pixel centres on fine ones)")
    pupil = np.zeros((n, n), dtype=complex)
    for field, index_y, index_x in arms:
        # Fine index i lies in retrieval pixel round(i / fine): pad the box to whole pixels.
        low_y, low_x = (np.floor(index_y[0] / fine + 0.5), np.floor(index_x[0] / fine + 0.5))
        start_y = int(round(low_y * fine - (fine - 1) / 2))
        start_x = int(round(low_x * fine - (fine - 1) / 2))
        pad_y0, pad_x0 = index_y[0] - start_y, index_x[0] - start_x
        rows = -(-(field.shape[0] + pad_y0) // fine) * fine
        cols = -(-(field.shape[1] + pad_x0) // fine) * fine
        padded = np.zeros((rows, cols), dtype=complex)
        padded[pad_y0 : pad_y0 + field.shape[0], pad_x0 : pad_x0 + field.shape[1]] = field
        binned = padded.reshape(rows // fine, fine, cols // fine, fine).mean(axis=(1, 3))
        y0, x0 = int(low_y) + n // 2, int(low_x) + n // 2
        pupil[y0 : y0 + binned.shape[0], x0 : x0 + binned.shape[1]] += binned
    focal = np.fft.fftshift(np.fft.fft2(np.fft.ifftshift(pupil)))
    return np.abs(focal) ** 2


def _finite_frame(arms, n, fine, axis):
    """Matrix Fourier transform of the fine fields onto ``n x n`` detector pixels whose
    frequencies are ``(j - axis) / (n pixel)``: no periodic copies, nothing wraps."""
    focal = np.zeros((n, n), dtype=complex)
    detector = np.arange(n)
    for field, index_y, index_x in arms:
        # exp(-2 pi i f x) with f = (j - a) / (n pixel) and x = i pixel / fine.
        my = np.exp(-2j * np.pi * np.outer(detector - axis[0], index_y) / (n * fine))
        mx = np.exp(-2j * np.pi * np.outer(index_x, detector - axis[1]) / (n * fine))
        focal += my @ field @ mx
    return np.abs(focal) ** 2


def full_and_inner(result, opd, radius: float, ref_radius: float, wavelength: float):
    """RMS error (waves) of a retrieval against the true ``opd`` over the pupil (full) and
    inside ``R - r`` (inner): the phase difference wrapped to one wave, piston removed over
    the pupil, so that whole-wave unwrapping choices do not count."""
    x, y = np.meshgrid(result.x, result.y)
    rho = np.hypot(x, y)
    inside = rho < radius * (1 - 1e-9)  # a pixel centred on the rim is out (docs/conventions.md)
    wfe = np.nan_to_num(result.wfe)
    diff = np.angle(np.exp(2j * np.pi * (wfe - opd(x, y)) / wavelength)) / (2 * np.pi)
    diff -= diff[inside].mean()
    return float(np.std(diff[inside])), float(np.std(diff[rho <= radius - ref_radius]))
