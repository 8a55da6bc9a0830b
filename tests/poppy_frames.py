"""Frames made by a second independent simulator, POPPY (test helper).

POPPY samples the two-arm pupil on its own wavefront grid (``setup.step`` metres): its
analytic apertures with their own grey edge pixels (``gray_pixel``), central obscuration
and spiders (``SecondaryObscuration``), and the WFE by its own Noll-normalised Zernike
optic (``ZernikeWFE``); its matrix Fourier transform (``MatrixFourierTransform``, symmetric
centring: the optical axis between the two central pixels of an even detector) forms the
image, turned by 180 degrees (:func:`frame`).  Nothing that makes a frame uses the
library's apertures, propagators or the retriever's operator, nor HCIPy's.  The instrument
is described by the same :class:`~hcipy_frames.HcipySetup` as HCIPy's frames (geometry,
sampling, WFE, ``aperture`` ``"circular"`` or ``"obscured"``, ``pixel_fine``, ``photons``);
the truth for :func:`hcipy_frames.errors` is that setup's analytic WFE (HCIPy's Zernike
functions), which tests/optics/retrieval/test_poppy_frames.py checks against POPPY's own
(:func:`opd`).
"""

from __future__ import annotations

import warnings

import astropy.units as u
import numpy as np
import poppy
from hcipy_frames import HcipySetup, detector_readout
from poppy.matrixDFT import MatrixFourierTransform


def _wave(setup: HcipySetup) -> poppy.Wavefront:
    """POPPY's pupil-plane wavefront grid holding both arms (an even number of samples)."""
    span = setup.baseline + 2 * setup.radius + 0.05
    samples = int(np.ceil(span / setup.step / 2)) * 2
    return poppy.Wavefront(wavelength=setup.wavelength, npix=samples, diam=samples * setup.step)


def _main(setup: HcipySetup):
    """POPPY's main aperture at ``-B / 2`` along x."""
    shift = {"shift_x": -setup.baseline / 2}
    disk = poppy.CircularAperture(radius=setup.radius, **shift)
    if setup.aperture == "circular":
        return disk
    if setup.aperture == "obscured":
        vanes = poppy.SecondaryObscuration(
            secondary_radius=setup.radius * setup.obscuration_ratio,
            n_supports=4,
            support_width=setup.spider_width,
            **shift,
        )
        return poppy.CompoundAnalyticOptic([disk, vanes], mergemode="and")
    raise ValueError(f"aperture must be circular or obscured for POPPY: {setup.aperture!r}")


def opd(setup: HcipySetup, wave: poppy.Wavefront | None = None) -> np.ndarray:
    """POPPY's WFE (m) of the setup's Zernike terms on its wavefront grid (0 off the disk)."""
    wave = wave or _wave(setup)
    coefficients = np.zeros(max(setup.terms) + 1)
    for j, value in setup.terms.items():
        coefficients[j - 1] = value * setup.wavelength
    optic = poppy.ZernikeWFE(
        coefficients=coefficients * u.m, radius=setup.radius, shift_x=-setup.baseline / 2
    )
    return np.asarray(optic.get_opd(wave))


def coordinates(setup: HcipySetup) -> tuple[np.ndarray, np.ndarray]:
    """The wavefront grid's (x, y) from the main pupil's centre (m)."""
    y, x = _wave(setup).coordinates()
    return np.asarray(x) + setup.baseline / 2, np.asarray(y)


def frame(setup: HcipySetup) -> np.ndarray:
    """POPPY's frame of the main pupil (WFE :func:`opd`) and a flat reference disk at ``+B``
    along x, on ``setup.n`` pixels of ``setup.pitch`` (each integrating ``pixel_fine``^2
    finer ones), with Poisson noise for ``setup.photons``."""
    if setup.band > 0:
        raise ValueError("POPPY frames are monochromatic here: band must be 0")
    wave = _wave(setup)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # astropy unit notes
        main = np.asarray(_main(setup).get_transmission(wave))
        reference = np.asarray(
            poppy.CircularAperture(
                radius=setup.ref_radius, shift_x=setup.baseline / 2
            ).get_transmission(wave)
        )
    field = main * np.exp(2j * np.pi / setup.wavelength * opd(setup, wave)) + reference
    # The detector's field of view in lambda / (the wavefront grid's width) units.
    width = wave.shape[0] * setup.step
    field_of_view = setup.n * setup.pitch / setup.focal_length / (setup.wavelength / width)
    fine = setup.pixel_fine
    transform = MatrixFourierTransform(centering="SYMMETRIC")
    # POPPY's forward transform has the + sign in its exponent (its matrixDFT's
    # documentation), ours and HCIPy's the - sign: its image is the point reflection of
    # theirs, read here as a detector turned by 180 degrees (symmetric centring maps the
    # axis onto itself).
    image = np.abs(transform.perform(field, field_of_view, setup.n * fine))[::-1, ::-1] ** 2
    return detector_readout(image, setup, fine)
