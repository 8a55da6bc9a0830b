"""The reference kernel a detector of finite extent sees: the disk's spectrum in the band.

A detector of ``n`` pixels of pitch ``p`` holds a field of view ``n p``: the frame's DFT is the
OTF convolved with the transform of that window, a sinc one pupil pixel
``delta = lambda F / (n p)`` wide, i.e. the OTF low-passed to the band ``|f| < 1 / (2 delta)``
of its lag-frequencies and sampled at ``delta``, at Nyquist.  The crossed lobe is then
exactly ``L[m] = sum_q U_b[q] k_b[q - m]`` with ``U_b`` the samples of the band-limited main
field and ``k_b`` those of the band-limited reference: the reference disk's continuous
spectrum ``K(f)`` kept inside the band, nothing aliased (docs/methods.md §2.5).  The
exact-area model (``oversample="exact"``) is instead the periodic transform of a pixel-box
field: its kernel spectrum carries the aliases ``sum_j sinc(delta (f + j / delta)) K(f + j /
delta)``, which differ from a finite detector's most where ``K`` is small, near its zeros, and
there the solution amplifies the difference into rings (HCIPy's frames: 0.0067 waves RMS
converged, against 0.0023 with this kernel).

:func:`band_limited_kernel` samples ``k_b`` on the kernel box, for a disk (optionally
obscured) of any centre and radius and an optional Gaussian softening of its edge (the
``edge_variance`` of :class:`~tiwfs.optics.retrieval.kernel_fit.KernelParameters`, an
edge profile), all continuous in the parameters, so that they can be fitted to the frame.
"""

from __future__ import annotations

import numpy as np
from scipy.special import j1

from tiwfs.optics.pupil.apertures import Aperture, CircularPupil
from tiwfs.optics.retrieval.fft_plans import fast_length

#: Pupil pixels of the band-limited kernel's tails kept each side of the disk: its spectrum
#: stops at the band edge, so its samples decay like a sinc; 2, 6 and 10 pixels gave the same
#: errors on HCIPy's frames (within 0.0001 waves).
BAND_REACH = 3
#: The kernel is synthesised on a grid this many times its box and cropped: the tails that
#: wrap round the synthesis grid are then 4 boxes away.
SYNTHESIS_FACTOR = 4


def disk_spectrum(frequency: np.ndarray, radius: float) -> np.ndarray:
    """``2 J1(2 pi r f) / (2 pi r f)``: a disk's spectrum normalised to 1 at ``f = 0``."""
    argument = 2 * np.pi * radius * frequency
    safe = np.where(argument > 0, argument, 1.0)
    return np.where(argument > 0, 2 * j1(safe) / safe, 1.0)


def check_band_reference(reference: Aperture) -> CircularPupil:
    """The reference as a disk, or ``ValueError``: the band kernel is a disk's spectrum."""
    if not isinstance(reference, CircularPupil) or reference.spider_vanes:
        raise ValueError(
            "oversample='band' needs a CircularPupil reference without spiders, got "
            f"{type(reference).__name__}"
        )
    return reference


def band_limited_kernel(
    reference: Aperture,
    ky: np.ndarray,
    kx: np.ndarray,
    pixel: float,
    edge_variance: float = 0.0,
) -> np.ndarray:
    """Samples ``k_b[n]`` on the kernel box's pupil-pixel indices ``(ky, kx)`` of the
    reference's band-limited transmission (module docstring), up to a constant factor (the
    solver normalises its kernels to unit sum).

    ``edge_variance``: the variance ``v`` (pupil pixels squared) of a Gaussian blur of the
    reference's edge, a factor ``exp(-2 pi^2 v delta^2 f^2)`` on its spectrum (negative
    values sharpen: the fit crosses zero smoothly).
    """
    disk = check_band_reference(reference)
    size = fast_length(SYNTHESIS_FACTOR * max(ky.size, kx.size))
    frequency = np.fft.fftfreq(size, d=pixel)  # exactly the band, [-1/2d, 1/2d)
    fx, fy = frequency[None, :], frequency[:, None]
    rho = np.hypot(fx, fy)
    spectrum = np.pi * disk.radius**2 * disk_spectrum(rho, disk.radius)
    if disk.obscuration_radius > 0:
        obscuration = disk.obscuration_radius
        spectrum = spectrum - np.pi * obscuration**2 * disk_spectrum(rho, obscuration)
    spectrum = spectrum * np.exp(-2 * np.pi**2 * edge_variance * (pixel * rho) ** 2)
    # Centre the disk on the box: the integer part of its centre by the crop, the fraction by
    # a phase ramp.
    cx, cy = disk.center[0] / pixel, disk.center[1] / pixel
    nx, ny = round(cx), round(cy)
    ramp = np.exp(-2j * np.pi * pixel * (fx * (cx - nx) + fy * (cy - ny)))
    # Real but for the unpaired Nyquist row and column, whose imaginary part is dropped.
    samples = np.fft.ifft2(spectrum * ramp).real
    return samples[np.ix_((ky - ny) % size, (kx - nx) % size)]
