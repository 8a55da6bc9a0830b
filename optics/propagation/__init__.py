"""The forward model: from a two-arm pupil to the detector frame (simulation only).

- :mod:`.two_arm` samples the main and reference arms on one pupil grid (eq. 1);
- :mod:`.fourier` propagates pupil fields to the detector (FFT or matrix Fourier transform,
  eq. 2);
- :mod:`.forward` (:class:`~.forward.ForwardModel`) makes frames: each wavelength of a
  :mod:`.spectrum`, each point of an extended :mod:`.source`, phase steps, and the read-out of
  a :mod:`.detector` (photons, read noise, saturation, ADC);
- :mod:`.imaging` gives the noiseless PSFs of a two-arm pupil.

Retrieval (:mod:`tiwfs.optics.retrieval`) never imports this package.

The names below are re-exported lazily (PEP 562, through ``lazy_loader``).
"""

import lazy_loader

__getattr__, __dir__, __all__ = lazy_loader.attach(
    __name__,
    submod_attrs={
        "detector": ["Detector", "Exposure"],
        "forward": ["ForwardModel"],
        "imaging": ["polychromatic_psf", "propagator", "psf"],
        "source": ["BANDS", "UniformDisk", "photon_rate", "photons_per_frame"],
        "spectrum": ["Spectrum"],
        "two_arm": ["CroppedPupil", "TwoArmPupil", "two_arm_pupil"],
    },
)
