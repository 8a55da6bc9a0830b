"""Spectrum samples: the top-hat band and the checks."""

import numpy as np
import pytest

from tiwfs.optics.propagation.spectrum import Spectrum

LAM = 632.8e-9


def test_a_top_hat_band_samples_both_ends_and_the_centre():
    band = Spectrum.top_hat(LAM, 20e-9, 5)
    np.testing.assert_allclose(band.wavelengths, LAM + np.array([-10, -5, 0, 5, 10]) * 1e-9)
    assert band.wavelengths[2] == LAM
    assert band.weights == (1.0,) * 5
    assert band.bandwidth == 20e-9 and len(band) == 5


def test_zero_bandwidth_is_the_centre_wavelength_alone():
    for mono in (Spectrum.top_hat(LAM, 0.0, 11), Spectrum.monochromatic(LAM)):
        assert mono.wavelengths == (LAM,) and mono.weights == (1.0,) and mono.bandwidth == 0.0


def test_explicit_samples_and_weights():
    spectrum = Spectrum(np.array([1e-6, 2e-6]), [1, 3])
    assert spectrum.wavelengths == (1e-6, 2e-6) and spectrum.weights == (1.0, 3.0)


@pytest.mark.parametrize(
    ("args", "match"),
    [
        (([],), "1-D of equal length"),
        (([[LAM]],), "1-D of equal length"),
        (([LAM, LAM], [1.0]), "1-D of equal length"),
        (([LAM], [-1.0]), "weights must be >= 0"),
        (([LAM, LAM], [0.0, 0.0]), "positive sum"),
        (([LAM], [float("nan")]), "positive sum"),
        (([LAM, 0.0],), "min_wavelength"),
        (([LAM], None, -1e-9), "bandwidth must be finite and >= 0, got -1e-09"),
    ],
)
def test_bad_spectra_are_refused(args, match):
    with pytest.raises(ValueError, match=match):
        Spectrum(*args)


@pytest.mark.parametrize(
    ("bandwidth", "samples", "match"),
    [
        (-1e-9, 5, "bandwidth must be finite and >= 0, got -1e-09"),
        (float("inf"), 5, "bandwidth must be finite"),
        (10e-9, 1, "spectral samples must be an integer >= 2 across a band, got 1"),
        (10e-9, 2.5, "spectral samples must be an integer"),
    ],
)
def test_bad_bands_are_refused(bandwidth, samples, match):
    with pytest.raises(ValueError, match=match):
        Spectrum.top_hat(LAM, bandwidth, samples)
