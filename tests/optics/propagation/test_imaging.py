"""Forward model (Henault 2005, eqs. 1-10) against Parseval, Airy, the 'Chinese hat' OTF and
the Fourier shift theorem.

Conventions pinned here: SI units; arrays ``[y, x]``; pupil origin on index ``n // 2``; the
focal field is ``sum a exp[-i 2 pi (u x + v y)]`` with ``u = x' / (lambda F)``; a WFE multiplies
the field by ``exp(+i 2 pi Delta / lambda)``; the optical axis sits on detector index ``n // 2``
unless a 0-based (fractional) ``(y, x)`` is given; ``sum(psf) = sum(|pupil field|^2)``.
"""

import math

import numpy as np
import pytest
from scipy.special import j1

from tiwfs.optics.propagation.fourier import FocalPropagator
from tiwfs.optics.propagation.imaging import polychromatic_psf, psf
from tiwfs.optics.propagation.two_arm import two_arm_pupil
from tiwfs.optics.pupil.apertures import CircularPupil, transmission
from tiwfs.optics.pupil.grid import PupilGrid
from tiwfs.optics.pupil.sampling import Geometry, Sampling

LAM = 1.0e-6
FOCAL = 20.0
PIX = 0.01  # pupil pixel (m)
FIRST_ZERO_J1 = 3.831705970207512  # first zero of J1: dark ring at 1.2197 lambda F / (2R)


def grid(n):
    c = (np.arange(n) - n // 2) * PIX
    return c[None, :], c[:, None]


def disk(n, radius_px, oversample=1):
    x, y = grid(n)
    return transmission(CircularPupil(radius_px * PIX), x, y, PIX, oversample)


def fft_sampling(n, wavelength=LAM):
    """Detector pitch that makes an n-point FFT land on the pixels."""
    return Sampling.from_pupil_pixel(n, wavelength, FOCAL, PIX)


def centred_propagator(n, **kwargs):
    s = fft_sampling(n)
    return FocalPropagator((n, n), PIX, LAM, FOCAL, (n, n), s.pixel_pitch, **kwargs)


def aberration(x, y):
    """A smooth, asymmetric test WFE (m) of ~0.1 wave RMS on a 0.2 m pupil."""
    rho2 = (x**2 + y**2) / 0.2**2
    return 1.2e-7 * rho2 - 0.8e-7 * (x * y) / 0.2**2 + 0.6e-7 * rho2 * x / 0.2


N_SMALL = 256
GEOM = Geometry(20.3 * PIX, 2.1 * PIX, 70.3 * PIX, math.radians(25))


@pytest.fixture(scope="module")
def aberrated_pupil():
    return two_arm_pupil(
        N_SMALL,
        PIX,
        GEOM,
        main_opd=aberration,
        reference_opd=lambda x, y: 3e-8 * x / GEOM.reference_radius,
        amplitude_ratio=0.7,
        oversample=4,
    )


# --------------------------------------------------------------------------- (1) Parseval


@pytest.mark.parametrize("axis", [None, (128.3, 127.6), (40, 200)])
def test_parseval_energy(aberrated_pupil, axis):
    pupil = aberrated_pupil
    s = fft_sampling(N_SMALL)
    image = psf(pupil, s, optical_axis=axis)
    energy = float((np.abs(pupil.field(LAM)) ** 2).sum(dtype=np.float64))
    # Independent bookkeeping of the same energy: the arms do not overlap.
    by_arms = (pupil.main.amplitude**2).sum() + (pupil.reference.amplitude**2).sum()
    assert energy == pytest.approx(by_arms, rel=1e-12)
    assert float(image.sum(dtype=np.float64)) == pytest.approx(energy, rel=1e-5)
    assert image.min() >= 0


def test_one_clear_pixel_is_one_unit_of_energy():
    n = 64
    a = np.zeros((n, n))
    a[n // 2 + 3, n // 2 - 5] = 1.0
    image = centred_propagator(n, dtype=np.complex128).intensity(a)
    # A single pixel radiates uniformly: 1/n^2 on each of the n^2 detector pixels.
    np.testing.assert_allclose(image, 1.0 / n**2, rtol=1e-12)


# --------------------------------------------------------------------------- (2) Airy


@pytest.fixture(scope="module")
def airy_setup():
    n, radius_px = 512, 64
    a = disk(n, radius_px, oversample=4)
    return n, radius_px, a, centred_propagator(n).intensity(a)


def test_main_pupil_alone_gives_the_airy_pattern(airy_setup):
    n, radius_px, a, image = airy_setup
    s = fft_sampling(n)
    c = n // 2
    assert np.unravel_index(image.argmax(), image.shape) == (c, c)
    offsets = np.arange(-24, 25)  # ~5 bright rings each side
    xprime = offsets * s.pixel_pitch
    v = 2 * np.pi * (radius_px * PIX) * xprime / (LAM * FOCAL)
    with np.errstate(invalid="ignore", divide="ignore"):
        airy = np.where(v == 0, 1.0, (2 * j1(v) / v) ** 2)
    row = image[c, c + offsets] / image[c, c]
    col = image[c + offsets, c] / image[c, c]
    assert np.abs(row - airy).max() < 3e-3
    assert np.abs(col - airy).max() < 3e-3
    # The first dark ring sits at 1.22 lambda F / D = 4.88 pixels here.
    ring = FIRST_ZERO_J1 / (2 * np.pi) * LAM * FOCAL / (radius_px * PIX) / s.pixel_pitch
    assert ring == pytest.approx(1.2197 * n / (2 * radius_px), rel=1e-4)


def test_airy_peak_is_squared_amplitude_sum_over_n2(airy_setup):
    n, _, a, image = airy_setup
    # E(0) = sum(a); the Parseval normalisation divides |E|^2 by n^2.
    assert float(image.max()) == pytest.approx(a.sum() ** 2 / n**2, rel=1e-5)
    assert float(image.sum(dtype=np.float64)) == pytest.approx((a**2).sum(), rel=1e-5)


# --------------------------------------------------------------------------- (3) OTF


def chinese_hat(q):
    q = np.clip(q, 0.0, 1.0)
    return (2 / np.pi) * (np.arccos(q) - q * np.sqrt(1 - q**2))


def test_disk_otf_is_the_chinese_hat():
    n, radius_px = 512, 64
    image = centred_propagator(n, dtype=np.complex128).intensity(disk(n, radius_px))
    # OTF = inverse FT of the PSF, origin on the optical axis (index n // 2), 1 at lag 0.
    otf = np.fft.fftshift(np.fft.ifft2(np.fft.ifftshift(image)))
    otf = otf / otf[n // 2, n // 2]
    lag = np.arange(n) - n // 2  # OTF pixel = lambda F / (n p) = PIX in pupil coordinates
    q = np.abs(lag) / (2 * radius_px)
    assert np.abs(otf[n // 2].real - chinese_hat(q)).max() < 1e-2
    assert np.abs(otf[:, n // 2].real - chinese_hat(q)).max() < 1e-2
    assert np.abs(otf.imag).max() < 1e-9  # a centro-symmetric real pupil: real OTF
    # Cut-off at 2R: nothing beyond.
    ly, lx = np.meshgrid(lag, lag, indexing="ij")
    assert np.abs(otf[np.hypot(lx, ly) > 2 * radius_px + 1]).max() < 1e-9


# --------------------------------------------------------------------------- (4) FFT vs MFT


@pytest.mark.parametrize("axis", [None, (128.3, 127.6)])
def test_fft_and_mft_agree_on_a_detector_window(aberrated_pupil, axis):
    pupil = aberrated_pupil
    s = fft_sampling(N_SMALL)
    full = psf(pupil, s, optical_axis=axis)
    ay, ax = axis or (N_SMALL // 2, N_SMALL // 2)
    m, y0, x0 = 64, 100, 90  # a 64 x 64 window with its corner at [100, 90]
    window = FocalPropagator(
        pupil.shape,
        PIX,
        LAM,
        FOCAL,
        (m, m),
        s.pixel_pitch,
        optical_axis=(ay - y0, ax - x0),
        support=pupil.support,
        dtype=np.complex128,
    )
    assert not window.uses_fft
    part = window.intensity(pupil.field(LAM, pupil.support))
    expected = full[y0 : y0 + m, x0 : x0 + m]
    np.testing.assert_allclose(part, expected, rtol=0, atol=2e-6 * full.max())


def test_mft_at_the_fft_scale_matches_fft_for_a_whole_detector(aberrated_pupil):
    # Same scale, a detector of another size (n + 2): the MFT must reproduce the FFT frame.
    pupil = aberrated_pupil
    s = fft_sampling(N_SMALL)
    full = psf(pupil, s)
    big = FocalPropagator(
        pupil.shape,
        PIX,
        LAM,
        FOCAL,
        (N_SMALL + 2, N_SMALL + 2),
        s.pixel_pitch,
        support=pupil.support,
    )
    assert not big.uses_fft
    image = big.intensity(pupil.field(LAM, pupil.support))
    np.testing.assert_allclose(image[1:-1, 1:-1], full, rtol=0, atol=2e-6 * full.max())


def test_fft_path_on_a_non_square_grid_matches_mft():
    ny, nx, radius = 128, 256, 20.0
    pitch = LAM * FOCAL / (nx * PIX)
    x = (np.arange(nx) - nx // 2) * PIX
    y = (np.arange(ny) - ny // 2) * PIX
    a = transmission(CircularPupil(radius * PIX), x[None, :], y[:, None], PIX)
    fft = FocalPropagator((ny, nx), PIX, LAM, FOCAL, (ny, nx), pitch, dtype=np.complex128)
    mft = FocalPropagator(
        (ny, nx),
        PIX,
        LAM,
        FOCAL,
        (ny + 2, nx),
        pitch,
        optical_axis=(ny // 2 + 1, nx // 2),
        dtype=np.complex128,
    )
    assert not mft.uses_fft
    reference = mft.intensity(a)[1:-1]
    # A round pupil gives a round PSF: same profile along x and y (independent of MFT too).
    c = (ny // 2, nx // 2)
    np.testing.assert_allclose(
        reference[c[0], c[1] - 8 : c[1] + 9],
        reference[c[0] - 8 : c[0] + 9, c[1]],
        atol=1e-6 * reference.max(),
    )
    image = fft.intensity(a)
    np.testing.assert_allclose(image, reference, atol=1e-6 * reference.max())


# --------------------------------------------------------------------------- (5) optical axis


def first_harmonics(image):
    """First Fourier harmonic of the row and column marginals, (y, x)."""
    n = image.shape[0]
    k = np.exp(2j * np.pi * np.arange(n) / n)
    return np.array([(image.sum(axis=1 - a) * k).sum() for a in (0, 1)])


def circular_shift(after, before):
    """Exact centroid shift between two periodic frames (pixels, (y, x)): the phase of the
    ratio of their first Fourier harmonics (Fourier shift theorem)."""
    ratio = first_harmonics(after) * np.conj(first_harmonics(before))
    return np.angle(ratio) * after.shape[0] / (2 * np.pi)


@pytest.mark.parametrize("axis", [(128.3, 127.6), (130.75, 121.1)])
def test_fractional_optical_axis_shifts_the_centroid(axis):
    n = N_SMALL
    pupil = two_arm_pupil(n, PIX, GEOM)  # centro-symmetric arms: first harmonic is real
    s = fft_sampling(n)
    centred = psf(pupil, s)
    shifted = psf(pupil, s, optical_axis=axis)
    np.testing.assert_allclose(
        circular_shift(shifted, centred), np.subtract(axis, n // 2), atol=1e-4
    )


def test_sub_pixel_axis_shifts_the_plain_first_moment():
    # The everyday centroid agrees too, to the PSF wings that wrap around the periodic frame.
    n, axis = N_SMALL, (128.3, 127.6)
    pupil = two_arm_pupil(n, PIX, GEOM)
    s = fft_sampling(n)
    k = np.arange(n)

    def moment(im):
        return (im.sum(axis=1) @ k / im.sum(), im.sum(axis=0) @ k / im.sum())

    shift = np.subtract(moment(psf(pupil, s, optical_axis=axis)), moment(psf(pupil, s)))
    np.testing.assert_allclose(shift, np.subtract(axis, n // 2), atol=3e-2)


def test_integer_optical_axis_is_a_roll(aberrated_pupil):
    s = fft_sampling(N_SMALL)
    centred = psf(aberrated_pupil, s)
    moved = psf(aberrated_pupil, s, optical_axis=(N_SMALL // 2 + 3, N_SMALL // 2 - 8))
    np.testing.assert_allclose(
        moved, np.roll(centred, (3, -8), axis=(0, 1)), rtol=0, atol=1e-6 * centred.max()
    )


# --------------------------------------------------------------------------- (6) polychromatic


def test_single_wavelength_equals_monochromatic(aberrated_pupil):
    s = fft_sampling(N_SMALL)
    mono = psf(aberrated_pupil, s)
    np.testing.assert_allclose(polychromatic_psf(aberrated_pupil, s, [LAM]), mono, rtol=1e-6)
    # Weights are normalised: two copies of the same wavelength with any weights.
    np.testing.assert_allclose(
        polychromatic_psf(aberrated_pupil, s, [LAM, LAM], weights=[1.0, 3.0]), mono, rtol=1e-5
    )
    # A wavelength a hair away goes through the MFT and lands on the same image.
    near = polychromatic_psf(aberrated_pupil, s, [LAM * (1 + 1e-8)])
    np.testing.assert_allclose(near, mono, rtol=0, atol=2e-6 * mono.max())


def first_dark_ring(row, centre):
    """Sub-pixel position (pixels from centre) of the first minimum of a radial cut."""
    r = row[centre:]
    k = next(i for i in range(1, r.size - 1) if r[i] <= r[i - 1] and r[i] <= r[i + 1])
    a, b, c = r[k - 1], r[k], r[k + 1]
    return k + 0.5 * (a - c) / (a - 2 * b + c)


def test_longer_wavelength_gives_a_wider_psf():
    n, radius_px = 256, 10.3
    geometry = Geometry(radius_px * PIX, 1.2 * PIX, 40.0 * PIX)
    # The reference is made negligible so that the main pupil's Airy pattern is measured.
    pupil = two_arm_pupil(n, PIX, geometry, amplitude_ratio=1e-4, oversample=8)
    s = fft_sampling(n)
    rings = []
    for scale in (1.0, 1.25, 1.6):
        image = polychromatic_psf(pupil, s, [scale * LAM])
        c = n // 2
        ring = 0.5 * (first_dark_ring(image[c], c) + first_dark_ring(image[:, c], c))
        # x'_0 = 1.2197 lambda F / (2R), in detector pixels.
        expected = FIRST_ZERO_J1 / np.pi * scale * LAM * FOCAL / (2 * radius_px * PIX)
        assert ring == pytest.approx(expected / s.pixel_pitch, rel=1e-2)
        rings.append(ring)
    assert rings[1] / rings[0] == pytest.approx(1.25, rel=5e-3)
    assert rings[2] / rings[0] == pytest.approx(1.6, rel=5e-3)


def test_polychromatic_energy_is_the_weighted_pupil_energy(aberrated_pupil):
    s = fft_sampling(N_SMALL)
    band = polychromatic_psf(aberrated_pupil, s, LAM * np.array([0.9, 1.0, 1.1]), [1, 2, 1])
    pupil = aberrated_pupil
    energy = (pupil.main.amplitude**2).sum() + (pupil.reference.amplitude**2).sum()
    # Each wavelength's PSF is laid on the detector at its own scale; nearly all of the light
    # stays on this detector, so the energy is kept to the far wings.
    assert band.sum() == pytest.approx(energy, rel=2e-3)


@pytest.mark.parametrize(
    ("wavelengths", "weights", "match"),
    [
        ([], None, "1-D of equal length"),
        ([[LAM]], None, "1-D of equal length"),
        ([LAM, LAM], [1.0], "1-D of equal length"),
        ([LAM], [-1.0], "weights must be >= 0"),
        ([LAM, LAM], [0.0, 0.0], "positive sum"),
        ([LAM, 0.0], None, "min_wavelength"),
        ([LAM, -LAM], None, "min_wavelength"),
    ],
)
def test_polychromatic_rejects_bad_spectra(aberrated_pupil, wavelengths, weights, match):
    with pytest.raises(ValueError, match=match):
        polychromatic_psf(aberrated_pupil, fft_sampling(N_SMALL), wavelengths, weights)


# --------------------------------------------------------------------------- (7) arms


def test_each_arm_opd_lives_only_inside_its_amplitude():
    # OPDs that are non-zero everywhere on the grid, or NaN away from the arm.
    def everywhere(x, y):
        return 1e-7 + 0 * x * y

    def nan_outside(x, y):
        # NaN only beyond the last grey rim pixel of the reference disk.
        return np.where(np.hypot(x, y) <= GEOM.reference_radius + PIX, -5e-8, np.nan)

    pupil = two_arm_pupil(
        N_SMALL, PIX, GEOM, main_opd=everywhere, reference_opd=nan_outside, oversample=4
    )
    main, ref = pupil.main, pupil.reference
    assert np.all(main.opd[main.amplitude == 0] == 0)
    assert np.all(ref.opd[ref.amplitude == 0] == 0)
    assert np.all(main.opd[main.amplitude > 0] == 1e-7)
    assert np.all(ref.opd[ref.amplitude > 0] == -5e-8)
    # The field in the reference arm carries the reference OPD only, and vice versa.
    field = pupil.field(LAM)
    assert np.isfinite(field).all()
    np.testing.assert_allclose(
        np.angle(field[ref.amplitude > 0]), 2 * np.pi * -5e-8 / LAM, atol=1e-12
    )
    np.testing.assert_allclose(
        np.angle(field[main.amplitude > 0]), 2 * np.pi * 1e-7 / LAM, atol=1e-12
    )


def test_reference_arm_opd_is_relative_to_its_own_centre():
    bx, by = GEOM.baseline_vector
    pupil = two_arm_pupil(N_SMALL, PIX, GEOM, reference_opd=lambda x, y: 1e-6 * x)
    x, y = pupil.coordinates()
    inside = pupil.reference.amplitude > 0
    xx = np.broadcast_to(x, pupil.shape)[inside]
    np.testing.assert_allclose(pupil.reference.opd[inside], 1e-6 * (xx - bx), atol=1e-15)


def test_amplitude_ratio_scales_the_reference_only():
    one = two_arm_pupil(N_SMALL, PIX, GEOM)
    half = two_arm_pupil(N_SMALL, PIX, GEOM, amplitude_ratio=0.5)
    np.testing.assert_array_equal(one.main.amplitude, half.main.amplitude)
    np.testing.assert_allclose(half.reference.amplitude, 0.5 * one.reference.amplitude)


def test_the_pupil_grid_and_its_support_box(aberrated_pupil):
    pupil = aberrated_pupil
    assert pupil.grid == PupilGrid(N_SMALL, PIX)
    x, y = pupil.coordinates()
    gx, gy = grid(N_SMALL)
    np.testing.assert_array_equal(x, gx)
    np.testing.assert_array_equal(y, gy)
    cropped = pupil.cropped()
    rows, cols = pupil.support
    assert cropped.region == pupil.support
    total = pupil.main.amplitude + pupil.reference.amplitude
    assert total[rows, cols].sum() == total.sum()  # the box holds all the light
    np.testing.assert_array_equal(cropped.amplitude, total[rows, cols])
    np.testing.assert_array_equal(cropped.reference, pupil.reference.amplitude[rows, cols] > 0)
    np.testing.assert_array_equal(pupil.field(LAM, pupil.support), cropped.field(LAM))
    cx, cy = cropped.coordinates()
    np.testing.assert_array_equal(cx, gx[:, cols])
    np.testing.assert_array_equal(cy, gy[rows, :])


# --------------------------------------------------------------------------- (8) errors


def test_empty_main_pupil_raises():
    # A disk always covers the origin pixel; an annulus between pixel centres covers nothing.
    ring = CircularPupil(0.5 * PIX, obscuration_radius=0.3 * PIX)
    with pytest.raises(ValueError, match="main pupil is empty"):
        two_arm_pupil(16, PIX, Geometry(0.5 * PIX, 0.2 * PIX, 4 * PIX), main_aperture=ring)


def test_reference_covering_no_pixel_raises():
    geometry = Geometry(3 * PIX, 0.3 * PIX, 10.5 * PIX)  # a 0.3-pixel disk between pixels
    with pytest.raises(ValueError, match="reference pupil .* covers no pixel"):
        two_arm_pupil(64, PIX, geometry)


@pytest.mark.parametrize("angle", [0.0, 90.0, 180.0, 270.0])
def test_reference_off_the_grid_raises(angle):
    geometry = Geometry(3 * PIX, 1 * PIX, 32.0 * PIX, math.radians(angle))  # edge past pixel 0
    with pytest.raises(ValueError, match="outside the 64 x 64 pupil grid"):
        two_arm_pupil(64, PIX, geometry)


@pytest.mark.parametrize("name", ["main_opd", "reference_opd"])
def test_wrong_opd_shape_raises(name):
    with pytest.raises(ValueError, match=rf"{name} must have the pupil grid shape \(64, 64\)"):
        two_arm_pupil(64, PIX, Geometry(5 * PIX, PIX, 20 * PIX), **{name: np.zeros((64, 63))})


@pytest.mark.parametrize(
    "kwargs",
    [{"pixel": 0.0}, {"amplitude_ratio": 0.0}, {"amplitude_ratio": -1.0}, {"oversample": 0}],
)
def test_bad_pupil_arguments_raise(kwargs):
    args = {"n": 64, "pixel": PIX, "geometry": Geometry(5 * PIX, PIX, 20 * PIX)} | kwargs
    with pytest.raises(ValueError):
        two_arm_pupil(**args)


def test_grey_reference_near_the_positive_edge_is_not_truncated():
    geometry = Geometry(6 * PIX, 3 * PIX, 28.9 * PIX)  # B + r = 31.9 px < 32 px: accepted
    mirror = Geometry(6 * PIX, 3 * PIX, 28.9 * PIX, math.pi)  # same disk at -x: fits
    left = two_arm_pupil(64, PIX, mirror, oversample=8).reference.amplitude.sum()
    try:
        right = two_arm_pupil(64, PIX, geometry, oversample=8).reference.amplitude.sum()
    except ValueError:
        return  # refusing the geometry would be fine too
    # The sub-sample grid is symmetric about x = 0, so the mirrored disk has the same area.
    assert right == pytest.approx(left, rel=1e-9)
