"""The Shack-Hartmann sensor against first-order optics: a spot moves by f times the slope.

Truths used: a tilt ``W = s_x x + s_y y`` moves every spot by ``f M (s_x, s_y)``; a defocus
``W = c (x^2 + y^2)`` has mean slope ``2 c (x_c, y_c)`` over a full square lenslet centred on
``(x_c, y_c)``; a quadratic wavefront's mean slopes over any set of samples are its gradient
at their centroid; Parseval's theorem over one period of the discrete transform.
"""

import numpy as np
import pytest

from tiwfs.optics.propagation.detector import Detector
from tiwfs.optics.pupil.grid import PupilGrid
from tiwfs.optics.sensors.centroiding import Slopes, measure_slopes
from tiwfs.optics.sensors.shack_hartmann import LensletArray, LensletGeometry
from tiwfs.optics.sensors.shack_hartmann_spots import (
    detector_image,
    expose_spots,
    refinement,
    spot_windows,
)
from tiwfs.optics.sensors.slope_reconstruction import (
    KEPT_SETS,
    SouthwellReconstructor,
    ZernikeReconstructor,
)

WAVELENGTH = 0.6328e-6
DIAMETER = 0.5
#: Largest centroid error allowed, in lambda f / d: the thresholded centre of gravity of a
#: Nyquist-sampled spot "pixel-locks" (measured here: 0.007 for the tilts, 0.013 for the
#: defocus; see docs/comparison_shack_hartmann.md).
CENTROID_TOLERANCE = 0.02


def disk_pupil(samples: int = 64, n: int = 96) -> tuple[PupilGrid, np.ndarray]:
    grid = PupilGrid(n, DIAMETER / samples)
    x, y = grid.mesh()
    return grid, (np.hypot(x, y) <= (samples - 1) / 2 * grid.pixel).astype(float)


def square_pupil(samples: int = 64, n: int = 80) -> tuple[PupilGrid, np.ndarray]:
    grid = PupilGrid(n, DIAMETER / samples)
    amplitude = np.zeros(grid.shape)
    low = grid.n // 2 - samples // 2
    amplitude[low : low + samples, low : low + samples] = 1.0
    return grid, amplitude


def spot_shifts(geometry: LensletGeometry, opd: np.ndarray) -> Slopes:
    image = detector_image(
        geometry, spot_windows(geometry, 2 * np.pi * opd / WAVELENGTH, WAVELENGTH)
    )
    return measure_slopes(geometry, image, threshold=0.05, window=3)


@pytest.mark.parametrize("shift", [(0.37, -0.81), (1.13, 0.29), (-1.87, 1.41)])
def test_a_tilt_moves_every_spot_by_f_times_the_slope(shift):
    grid, amplitude = disk_pupil()
    array = LensletArray.designed(8, 12, WAVELENGTH)
    geometry = LensletGeometry.on(array, grid, amplitude)
    unit = WAVELENGTH / geometry.size  # the pupil slope that moves a spot by lambda f / d
    x, y = grid.mesh()
    slopes = spot_shifts(geometry, shift[0] * unit * x + shift[1] * unit * y)
    # The centroid in metres at the detector, against f times the lenslet-plane slope.
    spot = array.focal_length * geometry.magnification
    expected = np.array(shift) * unit * array.focal_length * geometry.magnification
    spot_unit = WAVELENGTH * array.focal_length / array.pitch
    full = geometry.illumination > 1 - 1e-9
    partial = geometry.valid & ~full
    for measured, want in zip((slopes.x, slopes.y), expected, strict=True):
        error = np.abs(measured * spot - want) / spot_unit
        assert error[full].max() < CENTROID_TOLERANCE
        # A partial lenslet's spot is wider and lopsided: the threshold and the window bias
        # its centre of gravity more (measured up to 0.045 lambda f / d).
        assert error[partial].max() < 0.06


def test_a_defocus_moves_each_spot_in_proportion_to_its_lenslet_position():
    grid, amplitude = disk_pupil()
    array = LensletArray.designed(8, 12, WAVELENGTH)
    geometry = LensletGeometry.on(array, grid, amplitude)
    x, y = grid.mesh()
    curvature = 3 * WAVELENGTH / (DIAMETER / 2) ** 2  # 3 waves PTV over the pupil
    slopes = spot_shifts(geometry, curvature * (x**2 + y**2))
    full = geometry.illumination > 1 - 1e-9
    cx, cy = geometry.centres
    unit = WAVELENGTH / geometry.size
    assert full.sum() >= 16
    assert np.abs(slopes.x - 2 * curvature * cx[None, :])[full].max() / unit < CENTROID_TOLERANCE
    assert np.abs(slopes.y - 2 * curvature * cy[:, None])[full].max() / unit < CENTROID_TOLERANCE
    # Not a tautology: the edge spots did move by a good fraction of lambda f / d.
    assert np.abs(2 * curvature * cx).max() / unit > 1.0


def test_the_illumination_threshold_drops_partial_subapertures():
    grid, amplitude = square_pupil()
    low = grid.n // 2 - 32
    # The last lenslet column (8 samples) lets through 40 % of the light.
    amplitude[:, low + 56 : low + 64] *= np.sqrt(0.4)
    for threshold, kept in ((0.5, 7), (0.3, 8)):
        geometry = LensletGeometry.on(
            LensletArray.designed(8, 8, WAVELENGTH, threshold=threshold), grid, amplitude
        )
        np.testing.assert_allclose(geometry.illumination[:, 7], 0.4)
        np.testing.assert_allclose(geometry.illumination[:, :7], 1.0)
        assert geometry.valid.sum() == 8 * kept


def test_spot_energy_is_the_sampled_square_lenslet_fraunhofer_pattern():
    """A flat wave on a fully lit square lenslet sampled by ``M`` points across gives, per
    axis, ``sin^2(pi t) / (M sin(pi t / M))^2`` per ``lambda f / d`` (``t = u d / lambda f``;
    ``sinc^2(t)`` as ``M`` grows), times the light the lenslet receives."""
    grid, amplitude = square_pupil()
    array = LensletArray.designed(8, 12, WAVELENGTH)
    geometry = LensletGeometry.on(array, grid, amplitude)
    windows = spot_windows(geometry, np.zeros(grid.shape), WAVELENGTH)
    width = windows.shape[-1]
    q = array.spot_sampling(WAVELENGTH)
    across = 8 * refinement(geometry, WAVELENGTH)  # 8 pupil samples per lenslet, split
    t = (np.arange(width) - (width - 1) / 2) / q
    along = np.sum(np.sin(np.pi * t) ** 2 / (across * np.sin(np.pi * t / across)) ** 2) / q
    lenslet_light = geometry.blocks(amplitude**2).sum(axis=(2, 3))
    np.testing.assert_allclose(windows.sum(axis=(2, 3)), lenslet_light * along**2, rtol=1e-5)
    # The window misses the far wings (a few percent), and the detector never adds light.
    assert 0.9 < along**2 < 0.99
    assert detector_image(geometry, windows).sum() <= amplitude.sum() * (1 + 1e-12)


def test_seeded_noise_is_reproducible_and_the_photons_are_counted():
    grid, amplitude = disk_pupil()
    geometry = LensletGeometry.on(LensletArray.designed(8, 8, WAVELENGTH), grid, amplitude)
    detector = Detector.ideal(shot_noise=True, read_noise=2.0)
    flat = np.zeros(grid.shape)
    first = expose_spots(geometry, flat, WAVELENGTH, 1e6, detector, rng=11)
    again = expose_spots(geometry, flat, WAVELENGTH, 1e6, detector, rng=11)
    other = expose_spots(geometry, flat, WAVELENGTH, 1e6, detector, rng=12)
    np.testing.assert_array_equal(first.data, again.data)
    assert not np.array_equal(first.data, other.data)
    # All the photons reach the detector but for the sinc^2 wings past the outer lenslets'
    # neighbours (4 % with 8 pixels = +-2 lambda f / d per lenslet).
    assert 0.94e6 < first.electrons_expected.sum() <= 1e6 * (1 + 1e-9)


def quadratic(grid: PupilGrid, coefficients: tuple[float, float, float]):
    """``W = a x^2 + b y^2 + c x y`` and its gradient, as functions of position."""
    a, b, c = coefficients
    x, y = grid.mesh()
    return (
        a * x**2 + b * y**2 + c * x * y,
        (lambda x, y: 2 * a * x + c * y),
        (lambda x, y: 2 * b * y + c * x),
    )


def analytic_slopes(geometry: LensletGeometry, grad_x, grad_y) -> Slopes:
    """Mean slopes of a quadratic over each lenslet's lit samples: its gradient at their
    |a|^2-weighted centroid (the gradient is linear)."""
    x, y = geometry.grid.mesh()
    weight = geometry.blocks(geometry.amplitude**2)
    total = weight.sum(axis=(2, 3))
    with np.errstate(invalid="ignore"):
        mx = (geometry.blocks(x) * weight).sum(axis=(2, 3)) / total
        my = (geometry.blocks(y) * weight).sum(axis=(2, 3)) / total
    return Slopes(grad_x(mx, my), grad_y(mx, my), geometry.valid.copy())


def test_zonal_and_modal_reconstructions_recover_a_quadratic_from_its_slopes():
    grid, amplitude = disk_pupil(samples=96, n=128)
    geometry = LensletGeometry.on(LensletArray.designed(12, 8, WAVELENGTH), grid, amplitude)
    scale = WAVELENGTH / (DIAMETER / 2) ** 2
    truth, grad_x, grad_y = quadratic(grid, (0.6 * scale, -0.3 * scale, 0.5 * scale))
    slopes = analytic_slopes(geometry, grad_x, grad_y)
    support = amplitude > 0

    def error_waves(opd):
        residual = (opd - truth)[support]
        return np.std(residual) / WAVELENGTH

    assert np.all(np.isnan(SouthwellReconstructor(geometry).opd(slopes)[~support]))
    # Southwell is exact at the lenslet centres for a quadratic; the planar facets miss its
    # curvature inside each lenslet (1.8e-3 waves RMS here, from a d^2, b d^2, c d^2) and the
    # extended planes of the edge lenslets add the rest (3.5e-3 measured).
    assert error_waves(SouthwellReconstructor(geometry).opd(slopes)) < 5e-3
    # The quadratic is Zernike 4, 5 and 6 plus piston: exact to rounding.
    assert error_waves(ZernikeReconstructor(geometry, 2).opd(slopes)) < 1e-9


def test_spots_to_wavefront_recovers_a_low_order_wavefront():
    grid, amplitude = disk_pupil(samples=96, n=128)
    geometry = LensletGeometry.on(LensletArray.designed(12, 12, WAVELENGTH), grid, amplitude)
    scale = WAVELENGTH / (DIAMETER / 2) ** 2
    truth, _, _ = quadratic(grid, (0.4 * scale, -0.2 * scale, 0.3 * scale))
    slopes = spot_shifts(geometry, truth)
    support = amplitude > 0
    for reconstructor in (SouthwellReconstructor(geometry), ZernikeReconstructor(geometry, 6)):
        residual = (reconstructor.opd(slopes) - truth)[support]
        assert np.std(residual) / WAVELENGTH < 1 / 40, reconstructor.name


@pytest.mark.parametrize(
    ("change", "message"),
    [
        (dict(subapertures=1), "subapertures must lie in \\[2, 128\\], got 1"),
        (dict(pixels=65), "pixels must lie in \\[2, 64\\], got 65"),
        (dict(threshold=0.0), "threshold must lie in \\(0, 1\\], got 0.0"),
        (dict(focal_length=-1.0), "focal_length must be a finite positive number, got -1.0"),
    ],
)
def test_a_bad_lenslet_array_is_refused_with_its_name_value_and_limit(change, message):
    values = dict(subapertures=8, pitch=150e-6, focal_length=5e-3, pixels=8, threshold=0.5)
    with pytest.raises(ValueError, match=message):
        LensletArray(**{**values, **change})


def test_too_many_lenslets_for_the_pupil_sampling_is_refused():
    grid, amplitude = disk_pupil(samples=16, n=32)
    with pytest.raises(
        ValueError,
        match="subapertures = 12 gives 1.25 pupil samples per lenslet across a 15-sample pupil",
    ):
        LensletGeometry.on(LensletArray.designed(12, 8, WAVELENGTH), grid, amplitude)


def test_a_dark_lenslet_is_left_out_and_its_pupil_takes_a_neighbours_plane():
    grid, amplitude = disk_pupil()
    array = LensletArray.designed(8, 12, WAVELENGTH)
    geometry = LensletGeometry.on(array, grid, amplitude)
    x, y = grid.mesh()
    tilt = 0.8 * WAVELENGTH / geometry.size
    image = detector_image(
        geometry, spot_windows(geometry, 2 * np.pi * tilt * x / WAVELENGTH, WAVELENGTH)
    )
    image[3 * 12 : 4 * 12, 4 * 12 : 5 * 12] = 0.0  # lenslet (3, 4) reads nothing
    slopes = measure_slopes(geometry, image, window=3)
    assert not slopes.used[3, 4] and np.isnan(slopes.x[3, 4])
    assert slopes.used.sum() == geometry.valid.sum() - 1
    for reconstructor in (SouthwellReconstructor(geometry), ZernikeReconstructor(geometry, 3)):
        opd = reconstructor.opd(slopes)
        support = amplitude > 0
        residual = (opd - tilt * x)[support]
        assert np.all(np.isfinite(residual))
        assert np.std(residual) / WAVELENGTH < 0.01, reconstructor.name


def test_the_centroid_window_leaves_a_clean_spot_where_it_is_and_is_checked():
    grid, amplitude = disk_pupil()
    geometry = LensletGeometry.on(LensletArray.designed(8, 12, WAVELENGTH), grid, amplitude)
    x, y = grid.mesh()
    unit = WAVELENGTH / geometry.size
    image = detector_image(
        geometry,
        spot_windows(geometry, 2 * np.pi * unit * (1.1 * x - 0.6 * y) / WAVELENGTH, WAVELENGTH),
    )
    whole = measure_slopes(geometry, image)
    windowed = measure_slopes(geometry, image, window=3)
    full = geometry.illumination > 1 - 1e-9
    assert np.abs(whole.x - windowed.x)[full].max() / unit < 2e-3
    with pytest.raises(
        ValueError, match="centroid window must be None or in \\[1, 12\\] pixels, got 0"
    ):
        measure_slopes(geometry, image, window=0)
    with pytest.raises(ValueError, match="centroid threshold must lie in \\[0, 1\\), got 1.0"):
        measure_slopes(geometry, image, threshold=1.0)


def test_set_ups_for_frames_that_lost_lenslets_are_bounded():
    grid, amplitude = disk_pupil()
    geometry = LensletGeometry.on(LensletArray.designed(8, 8, WAVELENGTH), grid, amplitude)
    reconstructor = SouthwellReconstructor(geometry)
    zero = np.zeros(geometry.valid.shape)
    for lost in np.argwhere(geometry.valid)[:12]:
        used = geometry.valid.copy()
        used[tuple(lost)] = False
        opd = reconstructor.opd(
            Slopes(np.where(used, zero, np.nan), np.where(used, zero, np.nan), used)
        )
        np.testing.assert_allclose(opd[amplitude > 0], 0.0, atol=1e-15)  # flat stays flat
    assert len(reconstructor._others) == KEPT_SETS  # the full set is kept apart
