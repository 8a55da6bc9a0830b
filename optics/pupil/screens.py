"""Von Karman / Kolmogorov atmospheric phase screens by FFT filtering of white noise.

The high spatial frequencies come from one FFT of complex Gaussian noise shaped by the phase
power spectrum (Schmidt 2010, "Numerical Simulation of Optical Wave Propagation", listing
9.2).  A periodic FFT screen lacks the power below its lowest frequency ``1/D`` that dominates
large-scale Kolmogorov phase, so three levels of 3x3 sub-harmonics add it back (Lane,
Glindemann & Dainty 1992, in the form of Schmidt's listing 9.3; the refined grids of
Johansson & Gavel 1994 are not implemented).

Even so, a Kolmogorov screen keeps no power below ``1/(54 D)`` and its near-origin cells are
midpoint sums of a singular spectrum: its structure function reads about 10 % under
``6.88 (r/r0)^(5/3)`` at ``r ~ D/100`` and more as ``r`` grows (20-25 % at ``D/8``).  A
finite outer scale, which flattens the spectrum below ``1/L0``, shrinks that shortfall.
"""

from __future__ import annotations

import math

import numpy as np

from tiwfs.optics.pupil.grid import PupilGrid
from tiwfs.optics.pupil.sampling import require_positive

#: Kolmogorov phase PSD constant for f in cycles per metre, 0.0229 rounded as in Noll (1976).
PSD_CONSTANT = 0.023


def _check_outer_scale(outer_scale: float) -> None:
    """Raise ``ValueError`` unless ``outer_scale`` is positive; inf (Kolmogorov) is legal."""
    if np.isnan(outer_scale) or outer_scale <= 0:
        raise ValueError(f"outer_scale must be > 0 (np.inf for Kolmogorov), got {outer_scale!r}")


def von_karman_psd(
    f: np.ndarray, r0: float, outer_scale: float = np.inf, inner_scale: float = 0.0
) -> np.ndarray:
    """Modified von Karman phase power spectral density.

    ``PSD(f) = 0.023 r0^(-5/3) (f^2 + 1/L0^2)^(-11/6) exp(-(f/fm)^2)`` with
    ``fm = 5.92 / (2 pi l0)`` (Tatarskii's inner-scale cut-off; ``l0 = 0`` removes it).

    Parameters
    ----------
    f : array_like
        Spatial frequency magnitude in cycles per metre.
    r0 : float
        Fried parameter in metres, at the wavelength the phase is wanted at.
    outer_scale : float
        Outer scale ``L0`` in metres; ``np.inf`` gives the Kolmogorov spectrum, which is
        infinite at ``f = 0``.
    inner_scale : float
        Inner scale ``l0`` in metres, >= 0.

    Returns
    -------
    ndarray
        Phase PSD in rad^2 m^2 at the wavelength of ``r0``.
    """
    require_positive(r0=r0)
    _check_outer_scale(outer_scale)
    if not (np.isfinite(inner_scale) and inner_scale >= 0):
        raise ValueError(f"inner_scale must be finite and >= 0, got {inner_scale!r}")
    f = np.asarray(f, dtype=float)
    with np.errstate(divide="ignore"):
        psd = PSD_CONSTANT * r0 ** (-5 / 3) * (f**2 + outer_scale**-2.0) ** (-11 / 6)
    if inner_scale > 0:
        psd = psd * np.exp(-((f * 2 * math.pi * inner_scale / 5.92) ** 2))
    return psd


def _complex_gaussian(rng: np.random.Generator, shape: tuple[int, int]) -> np.ndarray:
    """Complex white noise: independent unit-variance real and imaginary parts, in that order."""
    return rng.standard_normal(shape) + 1j * rng.standard_normal(shape)


def _subharmonics(
    n: int, pixel: float, r0: float, outer_scale: float, rng: np.random.Generator
) -> np.ndarray:
    """Low-order phase (rad) from three 3x3 sub-harmonic grids below the FFT's ``1/D``."""
    coords = PupilGrid(n, pixel).axis()
    size = n * pixel
    low = np.zeros((n, n), dtype=complex)
    for level in (1, 2, 3):
        # Level p samples 3x3 frequencies spaced 1/(3^p D); its centre is level p + 1's cell.
        df = 1.0 / (3**level * size)
        freqs = np.array([-1.0, 0.0, 1.0]) * df
        psd = von_karman_psd(np.hypot(freqs[None, :], freqs[:, None]), r0, outer_scale)
        psd[1, 1] = 0.0
        amplitude = _complex_gaussian(rng, (3, 3)) * np.sqrt(psd) * df
        # exp(2 pi i (fx x + fy y)) is separable, so the 9 plane waves cost two small products.
        wave = np.exp(2j * np.pi * freqs[:, None] * coords[None, :])
        low += wave.T @ amplitude @ wave
    low = low.real
    return low - low.mean()


def phase_screen(
    n: int,
    pixel: float,
    r0: float,
    outer_scale: float = np.inf,
    rng: np.random.Generator | int | None = None,
    subharmonics: bool = True,
    r0_wavelength: float = 500e-9,
    inner_scale: float = 0.0,
) -> np.ndarray:
    """Random von Karman (or Kolmogorov) turbulence screen as an achromatic OPD.

    Parameters
    ----------
    n : int
        Screen size in pixels per side, >= 2.
    pixel : float
        Sample spacing in metres.
    r0 : float
        Fried parameter in metres at ``r0_wavelength``.
    outer_scale : float
        Outer scale ``L0`` in metres; ``np.inf`` (default) for Kolmogorov.
    rng : numpy.random.Generator or int, optional
        Random generator or seed; the same seed gives the same screen.  ``None`` draws fresh
        entropy (not reproducible).
    subharmonics : bool
        Add the low-frequency power the periodic FFT grid misses.  Keep it on for Kolmogorov
        or long outer scales wherever separations approach the screen size.
    r0_wavelength : float
        Wavelength in metres at which ``r0`` is given.
    inner_scale : float
        Inner scale ``l0`` in metres (0: none), see `von_karman_psd`.

    Returns
    -------
    ndarray, shape (n, n)
        Zero-mean optical path difference in metres: the phase at ``r0_wavelength`` times
        ``r0_wavelength / (2 pi)``, indexed ``[y, x]`` with the origin on index ``n // 2``.

    Raises
    ------
    ValueError
        If ``n`` is not an integer >= 2 or ``pixel``, ``r0``, ``outer_scale`` or
        ``r0_wavelength`` is not positive.
    """
    if isinstance(n, bool) or not isinstance(n, (int, np.integer)) or n < 2:
        raise ValueError(f"n must be an integer >= 2, got {n!r}")
    require_positive(pixel=pixel, r0=r0, r0_wavelength=r0_wavelength)
    _check_outer_scale(outer_scale)
    rng = np.random.default_rng(rng)

    df = 1.0 / (n * pixel)
    f = np.fft.fftfreq(n, d=pixel)
    psd = von_karman_psd(np.hypot(f[None, :], f[:, None]), r0, outer_scale, inner_scale)
    # Piston is arbitrary (and infinite for Kolmogorov); the sub-harmonics fill that cell.
    psd[0, 0] = 0.0
    # The real part of a sum of unit-variance complex plane waves has variance sum(PSD) df^2,
    # the integral of the PSD; the imaginary part would be a second, independent screen.
    phase = np.fft.fft2(_complex_gaussian(rng, (n, n)) * np.sqrt(psd) * df).real
    if subharmonics:
        phase += _subharmonics(n, pixel, r0, outer_scale, rng)
    return phase * (r0_wavelength / (2 * math.pi))
