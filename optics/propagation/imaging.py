"""The noiseless PSF of a two-arm pupil (Henault 2005, eqs. 9-10), mono- and polychromatic.

:func:`propagator` builds the transform of a :class:`~tiwfs.optics.propagation.two_arm.TwoArmPupil`
to the detector; :func:`psf` and :func:`polychromatic_psf` are the noiseless images of
:class:`tiwfs.optics.propagation.forward.ForwardModel` (which adds the spectrum, the source, the
detector and the phase steps).  This module is simulation only: retrieval lives in
:mod:`tiwfs.optics.retrieval.retriever` and never sees these fields.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from tiwfs.optics.propagation.forward import ForwardModel, focal_propagator
from tiwfs.optics.propagation.fourier import FocalPropagator
from tiwfs.optics.propagation.spectrum import Spectrum
from tiwfs.optics.propagation.two_arm import TwoArmPupil
from tiwfs.optics.pupil.sampling import Sampling


def propagator(
    pupil: TwoArmPupil,
    sampling: Sampling,
    wavelength: float | None = None,
    optical_axis: tuple[float, float] | None = None,
    workers: int = -1,
) -> FocalPropagator:
    """A propagator from ``pupil`` to the detector of ``sampling`` at ``wavelength``."""
    return focal_propagator(
        pupil.grid,
        pupil.support,
        sampling,
        wavelength or sampling.wavelength,
        optical_axis,
        workers,
    )


def psf(
    pupil: TwoArmPupil,
    sampling: Sampling,
    optical_axis: tuple[float, float] | None = None,
    workers: int = -1,
) -> np.ndarray:
    """Monochromatic two-aperture PSF at ``sampling.wavelength`` (eqs. 9-10), single precision.

    Normalised so that ``sum(psf) = sum(|a|^2)`` (the transmitted pupil energy) when the
    detector catches the whole field.
    """
    return ForwardModel(sampling, optical_axis=optical_axis, workers=workers).intensity(pupil)


def polychromatic_psf(
    pupil: TwoArmPupil,
    sampling: Sampling,
    wavelengths: Sequence[float],
    weights: Sequence[float] | None = None,
    optical_axis: tuple[float, float] | None = None,
    workers: int = -1,
) -> np.ndarray:
    """Weighted sum of monochromatic PSFs, each at its own focal-plane scale (double precision).

    The OPDs are achromatic (metres); each wavelength's phase is ``2 pi OPD / lambda`` and its
    PSF is laid on the common detector grid with scale ``x' = lambda F u`` (the bandwidth
    effect of section 4).  The weights (default uniform) are normalised to sum to 1.
    """
    model = ForwardModel(
        sampling, Spectrum(wavelengths, weights), optical_axis=optical_axis, workers=workers
    )
    return np.asarray(model.intensity(pupil), dtype=float)
