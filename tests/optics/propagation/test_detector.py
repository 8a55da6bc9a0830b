"""Detector model (tiwfs.optics.propagation.detector) against independent truth, one noise term at a
time.

Statistics use 256 x 256 = 65536 pixels: the sample mean of a Poisson(1000) field has a
standard error of 0.12 e-, its sample variance a relative one of sqrt(2 / N) = 0.55 %.
"""

import math

import numpy as np
import pytest

from tiwfs.optics.propagation.detector import Detector, Exposure, apply_pixel_mtf

N = 256
FLAT = np.ones((N, N))
NPIX = N * N


def flat_stats(detector, level, seed=1):
    """Mean and variance of a flat field at ``level`` photons per pixel, in electrons."""
    exposure = detector.expose(FLAT, level * NPIX, seed)
    electrons = detector.to_electrons(exposure.data)
    return electrons.mean(), electrons.var(), exposure


def test_poisson_flat_field_variance_equals_mean():
    det = Detector.ideal(shot_noise=True)
    mean, var, exposure = flat_stats(det, 1000.0)
    assert abs(mean - 1000.0) < 5 * math.sqrt(1000.0 / NPIX)
    assert var == pytest.approx(1000.0, rel=0.03)
    # Photon counts are integers when nothing else is added.
    assert np.array_equal(exposure.data, np.round(exposure.data))
    assert np.allclose(exposure.electrons_expected, 1000.0)


def test_read_noise_variance_adds():
    mean, var, _ = flat_stats(Detector.ideal(read_noise=10.0), 1000.0)
    assert abs(mean - 1000.0) < 5 * 10.0 / math.sqrt(NPIX)
    assert var == pytest.approx(100.0, rel=0.03)
    _, var, _ = flat_stats(Detector.ideal(read_noise=10.0, shot_noise=True), 1000.0)
    assert var == pytest.approx(1100.0, rel=0.03)


def test_dark_current_adds_dark_times_exposure_to_mean_and_variance():
    det = Detector.ideal(exposure=2.0, dark_current=50.0, shot_noise=True)
    mean, var, exposure = flat_stats(det, 1000.0)
    assert abs(mean - 1100.0) < 5 * math.sqrt(1100.0 / NPIX)
    assert var == pytest.approx(1100.0, rel=0.03)
    assert np.allclose(exposure.electrons_expected, 1100.0)
    # Dark alone (no light): photons = 0 is allowed.
    dark_only = Detector.ideal(exposure=2.0, dark_current=50.0).expose(FLAT, 0.0, 0)
    assert np.allclose(dark_only.data, 100.0)


def test_quantum_efficiency_scales_the_mean_and_keeps_poisson():
    det = Detector.ideal(quantum_efficiency=0.6, shot_noise=True)
    mean, var, _ = flat_stats(det, 1000.0)
    assert abs(mean - 600.0) < 5 * math.sqrt(600.0 / NPIX)
    assert var == pytest.approx(600.0, rel=0.03)


def ramp(n=64):
    return np.tile(np.arange(1.0, n + 1.0), (n, 1))


def test_full_well_flags_exactly_the_pixels_above_it():
    image = ramp()
    det = Detector.ideal(full_well=40.0)
    exposure = det.expose(image, image.sum(), 0)  # photons = image: pixel value = its e-
    expected_saturated = image > 40.0
    assert np.array_equal(exposure.saturated, expected_saturated)
    assert exposure.any_saturated
    assert np.all(exposure.data[expected_saturated] == 40.0)
    assert np.allclose(exposure.data[~expected_saturated], image[~expected_saturated])
    assert not Detector.ideal(full_well=64.0).expose(image, image.sum(), 0).any_saturated


def test_adc_gives_integers_in_range_and_flags_its_top_code():
    bits = 10
    det = Detector.ideal(adc_bits=bits, gain=2.0, read_noise=5.0, shot_noise=True)
    image = ramp()
    exposure = det.expose(image, image.sum() * 50.0, 3)  # up to 3200 e- = 1600 ADU > 1023
    data = exposure.data
    assert data.dtype == np.float32
    assert np.array_equal(data, np.round(data))
    assert data.min() >= 0 and data.max() == 2**bits - 1
    assert np.array_equal(exposure.saturated, data == 2**bits - 1)
    assert exposure.saturated[:, -1].all() and not exposure.saturated[:, :10].any()
    # Bias 0 and read noise: some dark pixels would read below 0 and are flagged, not hidden.
    dim = Detector.ideal(adc_bits=bits, read_noise=5.0).expose(FLAT, 0.0, 4)
    assert np.all(dim.data[dim.underflow] == 0)
    # N(0, 5) rounds below 0 for noise < -0.5 e-, i.e. P = 0.46 of the pixels.
    assert dim.underflow.mean() == pytest.approx(0.46, abs=0.02)
    assert not dim.saturated.any()


def test_gain_divides_and_bias_adds():
    image = ramp()
    det = Detector.ideal(gain=4.0, bias=100.0)
    exposure = det.expose(image, image.sum() * 10.0, 0)
    assert np.allclose(exposure.data, image * 10.0 / 4.0 + 100.0)
    assert np.allclose(det.to_electrons(exposure.data), image * 10.0)


def test_nonlinearity_form_and_round_trip():
    c2, c3 = -1.5e-6, 2.0e-12
    det = Detector.ideal(nonlinearity=(c2, c3), full_well=2.0e5, gain=3.0, bias=50.0)
    image = ramp()
    exposure = det.expose(image, image.sum() * 2000.0, 0)  # 2000 .. 128000 e-
    e = exposure.electrons_expected
    # Documented form: measured = e (1 + c2 e + c3 e^2), then / gain + bias.
    assert np.allclose(exposure.data, (e * (1 + c2 * e + c3 * e**2)) / 3.0 + 50.0, rtol=1e-6)
    assert not np.allclose(exposure.data, e / 3.0 + 50.0, rtol=1e-3)  # it really bends
    recovered = det.to_electrons(exposure.data)
    assert np.max(np.abs(recovered / e - 1)) < 1e-6


def test_nonlinearity_that_turns_over_inside_the_well_is_refused():
    # m(e) = e - 1e-5 e^2 peaks at e = 5e4 < full well.
    with pytest.raises(ValueError, match="nonlinearity"):
        Detector.ideal(nonlinearity=(-1e-5,), full_well=1e5)
    with pytest.raises(ValueError, match="nonlinearity"):
        Detector.ideal(nonlinearity=(-1e-5,))  # infinite well
    Detector.ideal(nonlinearity=(-1e-5,), full_well=4e4)  # increasing up to the well: fine


def sinusoid(n, ky, kx, amplitude=0.5):
    y, x = np.mgrid[0:n, 0:n]
    return 1.0 + amplitude * np.cos(2 * np.pi * (ky * y + kx * x) / n + 0.3)


def fourier_amplitude(image, ky, kx):
    n = image.shape[0]
    return 2 * abs(np.fft.fft2(image)[ky % n, kx % n]) / image.sum()


@pytest.mark.parametrize(("ky", "kx"), [(0, 5), (0, 24), (12, 0), (7, -19), (16, 16)])
def test_pixel_mtf_reduces_a_sinusoid_by_sinc_and_keeps_flux(ky, kx):
    n = 64
    image = sinusoid(n, ky, kx)
    det = Detector.ideal(pixel_mtf=True)
    photons = 1e6
    exposure = det.expose(image, photons, 0)
    assert exposure.data.sum() == pytest.approx(photons, rel=1e-6)
    ratio = fourier_amplitude(exposure.data.astype(float), ky, kx) / fourier_amplitude(
        image, ky, kx
    )
    assert ratio == pytest.approx(np.sinc(kx / n) * np.sinc(ky / n), rel=1e-5)


def test_pixel_mtf_is_the_box_integral_of_the_continuous_image():
    # Independent truth: average the continuous band-limited intensity on a fine sub-grid of
    # each pixel (midpoint rule, 200 x 200 points per pixel on one row of pixels).
    n, ky, kx = 32, 3, 11
    integrated = apply_pixel_mtf(sinusoid(n, ky, kx))
    sub = (np.arange(200) + 0.5) / 200 - 0.5
    row = 5
    for col in (0, 7, 20):
        yy = row + sub[:, None]
        xx = col + sub[None, :]
        value = 1.0 + 0.5 * np.cos(2 * np.pi * (ky * yy + kx * xx) / n + 0.3)
        assert integrated[row, col] == pytest.approx(value.mean(), rel=1e-5)


def test_same_seed_same_frame_different_seed_differs():
    det = Detector(0.8, 3.0, 1.0, 0.5, 5e4, 1.5, 14, bias=200.0)
    image = sinusoid(64, 2, 3)
    a = det.expose(image, 1e6, 42).data
    b = det.expose(image, 1e6, np.random.default_rng(42)).data
    c = det.expose(image, 1e6, 43).data
    assert np.array_equal(a, b)
    assert not np.array_equal(a, c)


def test_exposure_is_read_only_and_typed():
    exposure = Detector.ideal().expose(ramp(8), 10.0, 0)
    assert isinstance(exposure, Exposure)
    assert exposure.data.dtype == np.float32 and exposure.saturated.dtype == bool
    with pytest.raises(ValueError):
        exposure.data[0, 0] = 1.0


@pytest.mark.parametrize(
    ("changes", "word"),
    [
        ({"quantum_efficiency": 0.0}, "quantum_efficiency"),
        ({"quantum_efficiency": 1.01}, "quantum_efficiency"),
        ({"read_noise": -1.0}, "read_noise"),
        ({"dark_current": math.nan}, "dark_current"),
        ({"exposure": 0.0}, "exposure"),
        ({"full_well": 0.0}, "full_well"),
        ({"gain": -2.0}, "gain"),
        ({"adc_bits": 0}, "adc_bits"),
        ({"adc_bits": 25}, "adc_bits"),
        ({"adc_bits": 12.0}, "adc_bits"),
        ({"bias": -1.0}, "bias"),
        ({"adc_bits": 8, "bias": 300.0}, "bias"),
        ({"nonlinearity": (math.inf,)}, "nonlinearity"),
        ({"pixel_mtf": 1}, "pixel_mtf"),
    ],
)
def test_bad_detector_parameters_raise(changes, word):
    with pytest.raises(ValueError, match=word):
        Detector.ideal(**changes)


def test_bad_expose_inputs_raise():
    det = Detector.ideal()
    with pytest.raises(ValueError, match="photons"):
        det.expose(FLAT, -1.0, 0)
    with pytest.raises(ValueError, match="negative"):
        det.expose(FLAT - 2.0 * (np.arange(N) == 3)[None, :], 1.0, 0)
    with pytest.raises(ValueError, match="non-finite"):
        det.expose(np.where(FLAT > 0, np.nan, 0.0), 1.0, 0)
    with pytest.raises(ValueError, match="positive total"):
        det.expose(np.zeros((4, 4)), 1.0, 0)
    with pytest.raises(ValueError, match="2-D"):
        det.expose(np.ones(4), 1.0, 0)
    with pytest.raises(TypeError, match="rng"):
        det.expose(FLAT, 1.0, None)


def test_a_two_arm_psf_keeps_its_photons_through_the_pixel_mtf():
    from tiwfs.optics.propagation.imaging import psf
    from tiwfs.optics.propagation.two_arm import two_arm_pupil
    from tiwfs.optics.pupil.sampling import Geometry, Sampling

    n, pixel = 128, 0.01
    geometry = Geometry(10 * pixel, 2 * pixel, 36 * pixel)
    frame = psf(two_arm_pupil(n, pixel, geometry), Sampling.from_pupil_pixel(n, 1e-6, 5.0, pixel))
    det = Detector.ideal(quantum_efficiency=0.5, pixel_mtf=True)
    exposure = det.expose(frame, 2e6, 0)
    # The FFT PSF is band-limited, so the box integral is >= 0 and the flux is kept exactly.
    assert exposure.electrons_expected.sum() == pytest.approx(0.5 * 2e6, rel=1e-9)
    assert exposure.electrons_expected.min() >= 0
    # The central peak is smoothed (sinc < 1 at every non-zero frequency).
    peak = np.unravel_index(np.argmax(frame), frame.shape)
    assert exposure.data[peak] < 0.5 * 2e6 * frame[peak] / frame.sum()
