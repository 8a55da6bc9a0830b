"""The interior's smooth-phase inversion of the reference disk's average, against analytic
disk means and against plain estimates averaged by brute force over a finely sampled disk."""

import warnings

import numpy as np
import pytest
from scipy import ndimage

from tiwfs.analysis.paper.cases import CASES, simulate_case
from tiwfs.optics.evaluation.truth import on_retrieval_grid
from tiwfs.optics.pupil.apertures import CircularPupil
from tiwfs.optics.retrieval.interior import (
    UNEXPLAINED_LIMIT,
    InteriorInversion,
    disk_kernel,
)
from tiwfs.optics.retrieval.retriever import Retriever

N, PIXEL, R, r = 96, 1.0, 40.0, 6.3  # pupil pixels: R and r in units of the pixel
AXIS = (np.arange(N) - N // 2) * PIXEL
X, Y = np.meshgrid(AXIS, AXIS)
MASK = X**2 + Y**2 <= R**2


def in_pupil(x, y):
    return x**2 + y**2 <= R**2


def brute_force_plain(phase, center=(0.0, 0.0), samples=24, inside=in_pupil):
    """The disk average of exp(i phase(x, y)) over the pupil ``inside`` around every grid
    point, by direct summation over ``samples`` x ``samples`` sub-points per pixel of the disk
    (no FFT, no kernel array)."""
    step = (np.arange(samples) + 0.5) / samples - 0.5
    reach = int(np.ceil(r)) + 1
    offsets = (np.arange(-reach, reach + 1)[:, None] + step[None, :]).ravel()
    dy, dx = np.meshgrid(offsets, offsets, indexing="ij")
    keep = (dy - center[0]) ** 2 + (dx - center[1]) ** 2 <= r**2
    dy, dx = dy[keep], dx[keep]
    out = np.zeros((N, N), dtype=complex)
    for y0, x0 in zip(dy, dx, strict=True):
        xs, ys = X + x0 * PIXEL, Y + y0 * PIXEL
        out += np.where(inside(xs, ys), np.exp(1j * phase(xs, ys)), 0.0)
    return out / keep.sum()


def kernel(center=(0.0, 0.0), sampling="exact"):
    """The disk a plain value averages, centred ``center`` = (dy, dx) pixels off the point:
    a reference at pupil pixel (70 + dy, 30 + dx), read at whole pixels (70, 30)."""
    reference = CircularPupil(
        r * PIXEL, center=((30 + center[1]) * PIXEL, (70 + center[0]) * PIXEL)
    )
    return disk_kernel(reference, PIXEL, (70, 30), sampling)


def inversion(center=(0.0, 0.0), mask=MASK, pupil=R):
    return InteriorInversion(mask, AXIS, AXIS, PIXEL, pupil, r, kernel(center)[0])


def waves_rms(estimate, truth, region):
    difference = np.angle(np.exp(1j * (estimate - truth[region]))) / (2 * np.pi)
    return float(np.std(difference))


def test_the_disk_kernel_has_the_disks_area_and_centre():
    disk, half = kernel((0.3, -0.2))
    offsets = np.arange(-half, half + 1)
    assert disk.sum() == pytest.approx(1.0)
    # Exact pixel areas, weighted at the pixels' centres: the centroid within 0.005 pixel of
    # the disk's centre (an edge pixel's own part lies off its centre; measured 0.0018).
    assert np.sum(disk * offsets[:, None]) == pytest.approx(0.3, abs=5e-3)
    assert np.sum(disk * offsets[None, :]) == pytest.approx(-0.2, abs=5e-3)
    # The second moment of a uniform disk, r^2 / 4 per axis about its centre, within the
    # pixel-centre sampling's 1/12 pixel^2.
    spread = np.sum(disk * offsets[None, :] ** 2) - np.sum(disk * offsets[None, :]) ** 2
    assert abs(spread - r**2 / 4) < 0.1
    # Pixel-centre sampling: the pixels whose centres lie inside, equally weighted.
    centres, _ = kernel(sampling=1)
    assert np.count_nonzero(centres) == np.count_nonzero(offsets[:, None] ** 2 + offsets**2 < r**2)


def test_the_average_keeps_harmonic_functions_and_adds_half_r_squared_to_rho_squared():
    model = inversion()
    inner = model.interior
    harmonic = (X**2 - Y**2) / R**2
    assert np.allclose(model.average(harmonic)[inner].real, harmonic[inner], atol=1e-4)
    # The disk mean of x^2 + y^2 about a point is its value plus r^2 / 2.
    squared = (X**2 + Y**2) / R**2
    expected = squared[inner] + r**2 / 2 / R**2
    assert np.allclose(model.average(squared)[inner].real, expected, atol=2e-4)


@pytest.mark.parametrize("center", [(0.0, 0.0), (0.37, -0.21)])
def test_a_smooth_non_harmonic_phase_is_recovered_where_plain_is_blurred(center):
    # Coma, spherical and defocus of 0.15, 0.1 and 0.2 waves: the disk's average shifts them.
    def phase(x, y):
        u, v = x / R, y / R
        rho2 = u**2 + v**2
        return (
            2
            * np.pi
            * (
                0.15 * (3 * rho2 - 2) * u
                + 0.1 * (6 * rho2**2 - 6 * rho2 + 1)
                + 0.2 * (2 * rho2 - 1)
            )
        )

    plain = brute_force_plain(phase, center)
    model = inversion(center)
    estimate, record = model.fit(plain, 0.0)
    # A plain value at q averages the disk around q + center; the inversion gives the phase at
    # q itself (the deconvolved field's grid).
    truth = phase(X, Y)
    plain_error = waves_rms(np.angle(plain[model.interior]), truth, model.interior)
    assert record.used and record.unexplained < UNEXPLAINED_LIMIT
    assert plain_error > 1e-3
    # Measured 5.4e-5 and 1e-4 waves against plain's 0.0067 and more: the model's pupil-pixel
    # quadrature of a continuous field.
    assert waves_rms(estimate, truth, model.interior) < 1.5e-4


def test_segment_pistons_of_half_a_wave_and_tilts_are_recovered_on_each_segment():
    # Two halves of the pupil split by a 4-pixel gap, the right one 0.48 waves of piston and
    # 0.03 waves of tilt off the left (near the +-pi cut: a least-squares start would split
    # it), both with 0.1 waves of astigmatism: the plain map is blurred near the gap only,
    # the inversion's parts each get their own piston, tip and tilt.
    def inside(x, y):
        return in_pupil(x, y) & (np.abs(x) > 2.0)

    def phase(x, y):
        smooth = 0.1 * (x**2 - y**2) / R**2
        return 2 * np.pi * (smooth + (x > 0) * (0.48 + 0.03 * y / R))

    mask = inside(X, Y)
    model = inversion(mask=mask)
    estimate, record = model.fit(brute_force_plain(phase, samples=8, inside=inside), 0.0)
    assert model.parts == 2 and record.used
    assert waves_rms(estimate, phase(X, Y), model.interior) < 1e-4


def test_steps_keep_the_deconvolved_interior():
    # A piston step of 0.05 waves across the pupil (segments): no polynomial explains it.
    def phase(x, y):
        return 2 * np.pi * 0.05 * (x > 5.0)

    estimate, record = inversion().fit(brute_force_plain(phase, samples=8), 0.0)
    assert estimate is None and not record.used
    assert record.unexplained > 10 * UNEXPLAINED_LIMIT
    assert record.name == "deconvolved"


def test_the_noise_estimate_matches_added_noise_and_its_power_is_not_counted_as_structure():
    def phase(x, y):
        return 2 * np.pi * 0.1 * (x**2 - y**2) / R**2

    plain = brute_force_plain(phase, samples=8)
    rng = np.random.default_rng(3)
    power = 1e-6  # per sample, complex: the phase noise is sqrt(power / 2) / |P| radians
    noise = rng.normal(size=(2, N, N)) * np.sqrt(power / 2)
    estimate, record = inversion().fit(plain + noise[0] + 1j * noise[1], power)
    expected = np.sqrt(power / 2) / (2 * np.pi)
    assert record.noise == pytest.approx(expected, rel=0.05)
    assert record.used and record.unexplained < UNEXPLAINED_LIMIT
    assert estimate is not None


def test_a_grid_with_too_few_interior_pixels_is_not_fitted():
    small = X**2 + Y**2 <= (r + 1.5) ** 2
    model = inversion(mask=small, pupil=r + 1.5)
    estimate, record = model.fit(np.ones((N, N), dtype=complex), 0.0)
    assert estimate is None and not record.used and np.isnan(record.unexplained)


def _inner_error(case, interior):
    """A Table 1 case's deconvolved map: its error (waves RMS, piston removed) inside R - r
    against the simulation's truth, and its record of the interior."""
    truth, _, frame = simulate_case(case)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        retriever = Retriever.for_frame(
            frame, "deconvolve", support=truth.aperture, interior=interior
        )
        result = retriever.retrieve(frame)
    difference = np.nan_to_num(result.wfe) - on_retrieval_grid(truth.wfe, case.pupil_pixel, result)
    # Whole waves apart are the same field (segments of +-0.5 waves): wrapped, in metres.
    phase = np.angle(np.exp(2j * np.pi * difference / case.wavelength))
    difference = phase * case.wavelength / (2 * np.pi)
    pixel = float(result.x[1] - result.x[0])
    distance = ndimage.distance_transform_edt(np.pad(result.mask, 1))[1:-1, 1:-1] * pixel
    inner = distance > case.reference_diameter / 2
    return float(np.std(difference[inner])) / case.wavelength, result.acceptance


def test_a_smooth_table_1_case_takes_the_inversion_and_a_turbulent_one_keeps_the_solve():
    # Case 1 (defocus) and case 3 (segment pistons, +-0.5 waves): measured below 1e-7 waves
    # inside R - r against the solve's 0.00017 and 0.00006 (case 3's inner region: the
    # segments' parts farther than r from every gap).
    for case in (CASES[0], CASES[2]):
        smooth, record = _inner_error(case, True)
        solve, alone = _inner_error(case, False)
        assert record.interior == "smooth-phase inversion" and alone.interior == "deconvolved"
        assert smooth < 0.2 * solve
    # Case 4 (turbulence) leaves 0.04 waves to the polynomial: the solve's interior stays.
    _, turbulent = _inner_error(CASES[3], True)
    assert turbulent.interior == "deconvolved"
    assert turbulent.interior_unexplained > 100 * UNEXPLAINED_LIMIT
