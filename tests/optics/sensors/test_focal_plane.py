"""One pupil's focal plane against Fourier optics: Parseval, the on-axis peak, a tilt's shift."""

import math

import numpy as np
import pytest

from tiwfs.optics.pupil.grid import PupilGrid
from tiwfs.optics.sensors.focal_plane import FocalPlane, defocus_phase, focal_image


def disk(n: int, radius_pixels: float) -> np.ndarray:
    x, y = PupilGrid(n, 1.0).mesh()
    return (np.hypot(x, y) <= radius_pixels).astype(float)


def test_nyquist_plane_is_at_least_twice_the_pupil_and_fast():
    plane = FocalPlane.nyquist(134)
    assert plane.size >= 268 and plane.size == 270  # 2 x 3^3 x 5
    with pytest.raises(ValueError, match="oversampling must be >= 2"):
        FocalPlane.nyquist(64, 1.5)


def test_propagation_is_unitary_and_backward_inverts_it():
    rng = np.random.default_rng(0)
    plane = FocalPlane(32, 64)
    field = rng.normal(size=(32, 32)) + 1j * rng.normal(size=(32, 32))
    focal = plane.forward(field)
    assert np.sum(np.abs(focal) ** 2) == pytest.approx(np.sum(np.abs(field) ** 2), rel=1e-5)
    np.testing.assert_allclose(plane.backward(focal), field, atol=1e-5)


def test_on_axis_peak_of_a_clear_pupil_is_the_squared_area_over_the_samples():
    # Unitary DFT: the zero frequency is sum(A) / N, so the peak is (sum A)^2 / N^2.
    amplitude = disk(40, 18)
    plane = FocalPlane(40, 128)
    image = focal_image(plane, amplitude, np.zeros((40, 40)))
    assert image.sum() == pytest.approx(amplitude.sum(), rel=1e-6)
    assert image[64, 64] == pytest.approx(amplitude.sum() ** 2 / 128**2, rel=1e-6)
    assert np.unravel_index(np.argmax(image), image.shape) == (64, 64)


def test_a_tilt_of_k_cycles_across_the_padded_grid_moves_the_image_k_pixels():
    amplitude = disk(40, 18)
    plane = FocalPlane(40, 128)
    x, y = PupilGrid(40, 1.0).coordinates()
    tilt = 2 * math.pi * (5 * x - 3 * y) / 128  # 5 cycles along x, -3 along y per 128 pixels
    image = focal_image(plane, amplitude, np.broadcast_to(tilt, (40, 40)))
    assert np.unravel_index(np.argmax(image), image.shape) == (64 - 3, 64 + 5)


def test_defocus_phase_has_the_asked_ptv_over_the_radius():
    grid = PupilGrid(65, 0.01)
    x, y = grid.mesh()
    inside = np.hypot(x, y) <= 0.32
    phase = defocus_phase(grid, 0.32, 1.5)
    assert np.ptp(phase[inside]) / (2 * math.pi) == pytest.approx(1.5, rel=1e-12)
    with pytest.raises(ValueError, match="radius"):
        defocus_phase(grid, 0.0, 1.0)
