"""Reference-arm calibration: the fitted centre, radius and tilt against the simulated truth."""

import math
import warnings
from dataclasses import replace

import numpy as np
import pytest

from tiwfs.optics.io.frame import Frame
from tiwfs.optics.propagation.imaging import psf
from tiwfs.optics.propagation.two_arm import two_arm_pupil
from tiwfs.optics.pupil.sampling import Geometry, Sampling
from tiwfs.optics.pupil.zernike import synthesize
from tiwfs.optics.retrieval.reference.calibration import (
    calibrate_reference,
    estimate_reference_tilt,
)
from tiwfs.optics.retrieval.retriever import DeconvolutionWarning, Retriever

N, PIXEL, WAVELENGTH, FOCAL = 256, 0.01, 633e-9, 5.0
SAMPLING = Sampling.from_pupil_pixel(N, WAVELENGTH, FOCAL, PIXEL)
RADIUS, REF_RADIUS = 0.2, 0.04


def _aberration(x, y):
    return synthesize({5: 40e-9, 8: 60e-9, 11: 30e-9}, x, y, RADIUS)


def _error(result):
    x, y = np.meshgrid(result.x, result.y)
    diff = result.wfe[result.mask] - _aberration(x, y)[result.mask]
    return float(np.std(diff - diff.mean())) / WAVELENGTH


def mismatched_frame() -> tuple[Frame, Geometry, float]:
    """A frame whose true reference is 2 % larger, 0.3 / 0.14 px off and tilted, with a
    header that states the nominal reference; its true geometry and reference slope
    (``benchmarks/calibration_noise.py`` measures the same frame under noise)."""
    sampling = Sampling.from_pupil_pixel(N, WAVELENGTH, FOCAL, PIXEL)
    nominal = Geometry(RADIUS, REF_RADIUS, 0.7)
    truth = Geometry(RADIUS, REF_RADIUS * 1.02, 0.7 + 0.3 * PIXEL, 0.002)
    slope = 0.05 * WAVELENGTH / (2 * REF_RADIUS)
    pupil = two_arm_pupil(
        N,
        PIXEL,
        truth,
        main_opd=_aberration,
        reference_opd=lambda x, y: slope * x,
        oversample="exact",
    )
    data = psf(pupil, sampling).astype(np.float64)
    return Frame(data, WAVELENGTH, FOCAL, sampling.pixel_pitch, nominal), truth, slope


@pytest.fixture(scope="module")
def mismatched():
    """:func:`mismatched_frame` and its calibration."""
    frame, truth, slope = mismatched_frame()
    return frame, truth, slope, calibrate_reference(frame)


def test_the_true_reference_is_recovered(mismatched):
    frame, truth, slope, calibration = mismatched
    np.testing.assert_allclose(
        calibration.geometry.baseline_vector, truth.baseline_vector, atol=0.01 * PIXEL
    )
    assert calibration.geometry.reference_radius == pytest.approx(truth.reference_radius, rel=1e-3)
    np.testing.assert_allclose(calibration.reference_tilt, (slope, 0.0), atol=0.02 * slope)
    assert calibration.misfit < calibration.initial_misfit / 100


def test_calibration_restores_the_deconvolution_accuracy(mismatched):
    frame, _, _, calibration = mismatched
    # Uncalibrated, the deconvolution's model of the reference misfits the data: the guard
    # sees it and returns the plain map, which is worse than lambda/200 here.
    with pytest.warns(DeconvolutionWarning, match="calibrate it"):
        nominal = Retriever.for_frame(frame, "deconvolve", oversample="exact").retrieve(frame)
    assert nominal.fell_back
    plain = Retriever.for_frame(frame).retrieve(frame)
    calibrated = calibration.retriever(frame).retrieve(frame)
    assert not calibrated.fell_back
    assert _error(nominal) > 1 / 200
    assert _error(calibrated) < 1 / 1000
    assert _error(calibrated) < _error(plain) / 20


def test_calibration_under_photon_noise_reaches_the_true_references_accuracy(mismatched):
    # 1e9 photons in the frame: the noise, not the reference model, now limits the retrieval.
    frame, truth, slope, _ = mismatched
    rng = np.random.default_rng(1)
    counts = rng.poisson(frame.data / frame.data.sum() * 1e9).astype(np.float64)
    noisy = replace(frame, data=counts)
    calibration = calibrate_reference(noisy)
    offset = np.subtract(calibration.geometry.baseline_vector, truth.baseline_vector)
    # Measured over 3 seeds: centre within 0.009 px, radius 3e-4, slope 1.4 %.
    assert np.abs(offset).max() < 0.03 * PIXEL
    assert calibration.geometry.reference_radius == pytest.approx(truth.reference_radius, rel=1e-3)
    np.testing.assert_allclose(calibration.reference_tilt, (slope, 0.0), atol=0.05 * slope)
    calibrated = _error(calibration.retriever(noisy).retrieve(noisy))
    oracle = _error(
        Retriever(
            truth, noisy.sampling, "deconvolve", oversample="exact", reference_tilt=(slope, 0.0)
        ).retrieve(noisy)
    )
    # The nominal reference misfits the frame: its guard returns the plain map, with a
    # warning; what the user gets without the calibration is what is compared.
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", DeconvolutionWarning)
        nominal_retrieval = Retriever.for_frame(noisy, "deconvolve", oversample="exact")
        nominal = _error(nominal_retrieval.retrieve(noisy))
    assert calibrated < 1.1 * oracle  # as good as knowing the true reference
    assert calibrated < nominal / 5


def test_a_reference_tilt_is_estimated_from_the_frame_and_then_removed():
    # A tenth of a wave of tilt across the reference, at 30 degrees: the flat-reference model
    # then errs by ~lambda/50; the tilt is identifiable because only the true one lets the
    # support-constrained model fit the lobe.
    geometry = Geometry(RADIUS, REF_RADIUS, 0.7)
    slope = 0.1 * WAVELENGTH / (2 * REF_RADIUS)
    sx, sy = slope * math.cos(math.pi / 6), slope * math.sin(math.pi / 6)
    pupil = two_arm_pupil(
        N, PIXEL, geometry, main_opd=_aberration, reference_opd=lambda x, y: sx * x + sy * y
    )
    frame = psf(pupil, SAMPLING).astype(np.float64)
    # The nominal reference: the tilt is fitted against it, not against a self-calibrated
    # kernel (whose centre and radius would have absorbed part of the tilt's misfit).
    naive = Retriever(geometry, SAMPLING, "deconvolve", self_calibration=False)
    with pytest.warns(DeconvolutionWarning):  # the untilted model misfits: plain map back
        assert _error(naive.retrieve(frame)) > 1 / 100
    estimate = estimate_reference_tilt(naive, frame)
    np.testing.assert_allclose(estimate, (sx, sy), atol=slope * 0.01)
    calibrated = Retriever(geometry, SAMPLING, "deconvolve", reference_tilt=estimate)
    result = calibrated.retrieve(frame)
    # Measured 3.8e-5 waves, the interior from the smooth-phase inversion of the demodulated
    # lobe (1.2e-4 the solve alone; 1.2e-3 while the inversion's disk was sampled other than
    # the solver's, which a tilted reference showed).
    assert _error(result) < 1 / 5000
    assert result.acceptance.interior == "smooth-phase inversion"


def test_the_tilt_estimate_needs_a_deconvolving_retriever():
    plain = Retriever(Geometry(RADIUS, REF_RADIUS, 0.7), SAMPLING)
    with pytest.raises(ValueError, match="retriever.method must be .* got 'plain'"):
        estimate_reference_tilt(plain, np.ones((N, N)))
