"""The forward model against the crossed OTF term: phase steps, source extent, spectrum, detector.

The inverse DFT of a frame is the (circular) autocorrelation of the pupil field; at the lag
``B`` of the baseline it is the crossed term ``sum a_r(x) a_m*(x - B)``, so a reference phase
step ``delta`` multiplies it by ``exp(+-i delta)`` and a source point of direction ``alpha`` by
``exp(+-i 2 pi alpha . B / lambda)`` (both arms tilt together), exactly, whatever the WFE.
"""

import math

import numpy as np
import pytest
from scipy.special import j1

from tiwfs.optics.propagation.detector import Detector
from tiwfs.optics.propagation.forward import ForwardModel
from tiwfs.optics.propagation.imaging import psf
from tiwfs.optics.propagation.source import UniformDisk
from tiwfs.optics.propagation.spectrum import Spectrum
from tiwfs.optics.propagation.two_arm import CroppedPupil, two_arm_pupil
from tiwfs.optics.pupil.sampling import Geometry, Sampling
from tiwfs.optics.pupil.support import PupilSupport

LAM = 1.0e-6
FOCAL = 20.0
PIX = 0.01
N = 256
B_PIXELS = 70
GEOM = Geometry(20 * PIX, 2.5 * PIX, B_PIXELS * PIX)  # baseline along +x, whole pixels
SAMPLING = Sampling.from_pupil_pixel(N, LAM, FOCAL, PIX)


def aberration(x, y):
    """A smooth, asymmetric WFE (m) of ~0.1 wave RMS on the main pupil."""
    rho2 = (x**2 + y**2) / GEOM.pupil_radius**2
    return 1.2e-7 * rho2 - 0.8e-7 * x * y / GEOM.pupil_radius**2


@pytest.fixture(scope="module")
def pupil():
    return two_arm_pupil(
        N, PIX, GEOM, main_opd=aberration, reference_opd=lambda x, y: 2e-8 * y / PIX / 3
    )


def lobe_centre(image: np.ndarray) -> tuple[complex, complex]:
    """The frame's inverse DFT at the lags +B and -B (the two crossed terms)."""
    otf = np.fft.ifft2(np.asarray(image, dtype=float))
    return complex(otf[0, B_PIXELS]), complex(otf[0, -B_PIXELS])


def test_a_monochromatic_point_source_frame_is_the_psf(pupil):
    model = ForwardModel(SAMPLING)
    np.testing.assert_array_equal(model.intensity(pupil), psf(pupil, SAMPLING))
    (image,) = model.images(pupil)
    assert image.dtype == np.float32
    energy = (pupil.main.amplitude**2).sum() + (pupil.reference.amplitude**2).sum()
    assert image.sum() == pytest.approx(energy, rel=1e-5)  # Parseval


@pytest.mark.parametrize("step", [0.4, math.pi / 2, 2.5])
def test_a_phase_step_turns_the_crossed_term_by_the_step(pupil, step):
    model = ForwardModel(SAMPLING)
    flat, stepped = model.images(pupil, [0.0, step])
    plus0, minus0 = lobe_centre(flat)
    plus, minus = lobe_centre(stepped)
    turn_plus, turn_minus = plus / plus0, minus / minus0
    assert abs(turn_plus) == pytest.approx(1.0, abs=1e-4)
    assert abs(abs(np.angle(turn_plus)) - step) < 1e-4
    assert turn_plus * turn_minus == pytest.approx(1.0, abs=1e-4)  # the two lobes conjugate
    # The central term does not see the reference piston.
    np.testing.assert_allclose(stepped.sum(), flat.sum(), rtol=1e-5)


def test_a_phase_step_is_a_constant_reference_opd_of_step_lambda_over_2_pi():
    # The independent path the stepped-frame tests rely on: the step as a reference-arm OPD
    # that two_arm_pupil itself lays on the reference disk, frame by frame.
    steps = [0.0, math.pi / 2, 2.5, -1.0]
    stepped = ForwardModel(SAMPLING).images(two_arm_pupil(N, PIX, GEOM, aberration), steps)
    for step, image in zip(steps, stepped, strict=True):
        piston = np.full((N, N), step * LAM / (2 * np.pi))
        pupil = two_arm_pupil(N, PIX, GEOM, aberration, reference_opd=piston)
        np.testing.assert_array_equal(image, psf(pupil, SAMPLING))


def test_a_full_wave_step_is_no_step(pupil):
    flat, full = ForwardModel(SAMPLING).images(pupil, [0.0, 2 * math.pi])
    np.testing.assert_allclose(full, flat, rtol=0, atol=1e-5 * flat.max())


def test_a_step_moves_only_the_reference_pixels(pupil):
    cropped = pupil.cropped()
    stepped = cropped.stepped(1e-7)
    moved = stepped.opd != cropped.opd
    np.testing.assert_array_equal(moved, cropped.reference)
    np.testing.assert_allclose(stepped.opd[moved] - cropped.opd[moved], 1e-7, rtol=1e-9)


def test_a_uniform_disk_source_blurs_the_crossed_term_as_van_cittert_zernike(pupil):
    x = 1.6
    theta = x * LAM / (math.pi * GEOM.baseline)
    source = UniformDisk(theta, rings=6)
    point = lobe_centre(ForwardModel(SAMPLING).images(pupil)[0])[0]
    extended = lobe_centre(ForwardModel(SAMPLING, source=source).images(pupil)[0])[0]
    # Each point multiplies the crossed term by exp(+-i 2 pi alpha_x B / lambda): the sum of
    # the points' phasors is the fringe visibility, exactly.
    points, weights = source.points()
    phasors = np.sum(weights * np.exp(2j * np.pi * points[:, 0] * GEOM.baseline / LAM))
    assert extended / point == pytest.approx(phasors, abs=2e-4)
    assert abs(phasors) == pytest.approx(2 * j1(x) / x, abs=0.01)


def test_a_band_is_the_weighted_sum_of_its_wavelengths(pupil):
    wavelengths, weights = [0.97 * LAM, LAM, 1.05 * LAM], [1.0, 2.0, 0.5]
    band = ForwardModel(SAMPLING, Spectrum(wavelengths, weights)).intensity(pupil)
    assert band.dtype == np.float64
    each = [ForwardModel(SAMPLING, Spectrum.monochromatic(w)).intensity(pupil) for w in wavelengths]
    expected = sum(w * image for w, image in zip(weights, each, strict=True)) / sum(weights)
    np.testing.assert_allclose(band, expected, rtol=1e-6, atol=1e-7 * band.max())
    energy = (pupil.main.amplitude**2).sum() + (pupil.reference.amplitude**2).sum()
    assert band.sum() == pytest.approx(energy, rel=2e-3)  # each wavelength keeps its energy


def test_the_cropped_fast_path_is_the_pupil_path(pupil):
    model = ForwardModel(SAMPLING, Spectrum.top_hat(LAM, 0.02 * LAM, 3))
    cropped = pupil.cropped()
    assert isinstance(cropped, CroppedPupil)
    np.testing.assert_array_equal(model.intensity(cropped, 0.7), model.intensity(pupil, 0.7))
    assert model.propagators(pupil.grid, pupil.support) is model.propagators(
        pupil.grid, pupil.support
    )


def test_frames_carry_the_model_and_the_pupil(pupil):
    support = PupilSupport(obscuration=0.2)
    model = ForwardModel(SAMPLING, Spectrum.top_hat(LAM, 2e-8, 3), optical_axis=(127.5, 130.25))
    frames = model.frames(pupil, [0.0, 1.0], support=support)
    assert len(frames) == 2
    for frame, step in zip(frames, [0.0, 1.0], strict=True):
        assert frame.crpix == (131.25, 128.5)  # 1-based (x, y)
        assert frame.optical_axis == (127.5, 130.25)
        assert frame.bandwidth == 2e-8 and frame.support == support
        assert frame.geometry == GEOM and frame.extra == {}
        assert (frame.wavelength, frame.focal_length) == (LAM, FOCAL)
        assert frame.pixel_pitch == SAMPLING.pixel_pitch
        np.testing.assert_array_equal(frame.data, model.images(pupil, [step])[0])
    default = ForwardModel(SAMPLING).frames(pupil)[0]
    assert default.crpix == (N / 2 + 1, N / 2 + 1) and default.support == PupilSupport()


def test_a_pupil_per_step_is_not_stepped_again(pupil):
    asked = []

    def pupil_at(step):
        asked.append(step)
        return pupil

    frames = ForwardModel(SAMPLING).frames(pupil_at, [0.0, 2.0])
    assert asked == [0.0, 2.0]
    np.testing.assert_array_equal(frames[1].data, frames[0].data)


def test_a_detector_reads_the_frames_out_with_one_generator(pupil):
    photons = 1e7
    model = ForwardModel(SAMPLING, detector=Detector.ideal(shot_noise=True), photons=photons)
    frames = model.frames(pupil, [0.0, 0.0], rng=3)
    first, second = (frame.data for frame in frames)
    # An ideal detector counts photons: the total is Poisson around the photon budget.
    assert first.sum() == pytest.approx(photons, abs=5 * math.sqrt(photons))
    assert not np.array_equal(first, second)  # one generator for the set, not one per frame
    assert frames[0].extra == {"PHOTONS": photons, "GAIN": 1.0, "BIAS": 0.0, "NSATUR": 0}
    again = model.frames(pupil, [0.0, 0.0], rng=np.random.default_rng(3))
    np.testing.assert_array_equal(again[0].data, first)
    np.testing.assert_array_equal(model.images(pupil, [0.0], rng=3)[0], first)


def test_a_detector_needs_photons_and_a_generator(pupil):
    with pytest.raises(ValueError, match="detector and photons go together"):
        ForwardModel(SAMPLING, detector=Detector.ideal())
    with pytest.raises(ValueError, match="detector and photons go together"):
        ForwardModel(SAMPLING, photons=1e6)
    model = ForwardModel(SAMPLING, detector=Detector.ideal(), photons=1e6)
    with pytest.raises(ValueError, match="needs rng"):
        model.images(pupil)
