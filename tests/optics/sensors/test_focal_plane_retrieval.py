"""Gerchberg-Saxton and phase diversity recover known low-order wavefronts from noiseless frames.

Acceptance of issue 15: lambda/100 RMS.  The twin ambiguity of an in-focus frame is shown, not
hidden: ``phi(x)`` and ``-phi(-x)`` give the same image, so error reduction fixes the odd part
of a wavefront and stagnates on a purely even one from a flat start; one defocused frame more
(phase diversity) lifts it.
"""

import math

import numpy as np
import pytest

from tiwfs.optics.pupil.grid import PupilGrid
from tiwfs.optics.pupil.zernike import synthesize, zernike_basis
from tiwfs.optics.sensors.focal_plane import FocalPlane, defocus_phase, focal_image
from tiwfs.optics.sensors.phase_retrieval import error_reduction, phase_diversity

N = 64
RADIUS = 30.0  # pupil pixels
GRID = PupilGrid(N, 1.0)
X, Y = GRID.coordinates()
SUPPORT = np.hypot(*GRID.mesh()) <= RADIUS
AMPLITUDE = SUPPORT.astype(float)
PLANE = FocalPlane.nyquist(N)


def wavefront(waves: dict[int, float]) -> np.ndarray:
    """Radians of unit-RMS Noll Zernikes given in waves RMS."""
    return 2 * math.pi * synthesize(waves, X, Y, RADIUS, SUPPORT)


def error_waves(retrieved: np.ndarray, truth: np.ndarray) -> float:
    difference = (retrieved - truth)[SUPPORT]
    return float(np.std(difference)) / (2 * math.pi)


def twin(phase: np.ndarray) -> np.ndarray:
    """``-phi(-x)`` on the grid whose origin is index N // 2 (index k <-> N - k)."""
    flipped = np.zeros_like(phase)
    flipped[1:, 1:] = phase[:0:-1, :0:-1]
    return -flipped


LOW_ORDER = {2: 0.05, 7: 0.06, 8: 0.03, 5: 0.04, 6: 0.02}  # tilt, coma, astigmatism, waves RMS


def test_error_reduction_recovers_a_low_order_wavefront_to_a_hundredth_of_a_wave():
    truth = wavefront(LOW_ORDER)
    result = error_reduction(focal_image(PLANE, AMPLITUDE, truth), AMPLITUDE, PLANE, 200)
    assert error_waves(result.phase, truth) < 0.01
    assert np.isnan(result.phase[~SUPPORT]).all()
    assert result.iterations <= 200 and result.seconds > 0 and result.stopping


def test_an_in_focus_image_cannot_tell_a_wavefront_from_its_twin():
    truth = wavefront(LOW_ORDER)
    image = focal_image(PLANE, AMPLITUDE, truth)
    # The twin differs from the truth by the even part twice ...
    assert error_waves(twin(truth), truth) > 0.05
    # ... yet gives the same in-focus image (the pupil is centro-symmetric on this grid).
    np.testing.assert_allclose(focal_image(PLANE, AMPLITUDE, twin(truth)), image, atol=1e-9)


def test_error_reduction_stagnates_on_a_pure_defocus_from_a_flat_start():
    truth = wavefront({4: 0.1})
    result = error_reduction(focal_image(PLANE, AMPLITUDE, truth), AMPLITUDE, PLANE, 200)
    # A real-valued start and a centro-symmetric image keep the field real: no phase appears.
    assert error_waves(result.phase, truth) == pytest.approx(0.1, rel=0.05)
    assert result.misfit > 1e-3  # and the misfit says so


@pytest.mark.parametrize(
    "waves", [{4: 0.1}, {4: -0.1}, LOW_ORDER], ids=["defocus+", "defocus-", "low-order"]
)
def test_phase_diversity_recovers_even_aberrations_with_their_sign(waves):
    truth = wavefront(waves)
    diversity = defocus_phase(GRID, RADIUS, 1.0)
    images = [focal_image(PLANE, AMPLITUDE, truth, d) for d in (0 * diversity, diversity)]
    modes = zernike_basis(range(2, 12), X, Y, RADIUS, SUPPORT)
    result = phase_diversity(images, [0 * diversity, diversity], AMPLITUDE, PLANE, modes)
    assert error_waves(result.phase, truth) < 0.01
    assert result.converged and result.iterations > 0


def test_bad_frames_are_refused_with_their_shape():
    with pytest.raises(ValueError, match=r"image 0 must be 128 x 128"):
        error_reduction(np.ones((10, 10)), AMPLITUDE, PLANE)
    with pytest.raises(ValueError, match="one diversity phase per image"):
        phase_diversity([np.ones((128, 128))], [], AMPLITUDE, PLANE)
