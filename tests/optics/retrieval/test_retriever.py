"""Crossed-OTF retrieval (Henault 2005, eqs. 11-17) against the discrete and analytic lobe,
known Zernike wavefronts, segment pistons and the Fourier shift theorem.

Set-up: a 512 x 512 frame whose OTF pixel is 1 cm in pupil coordinates, R = 47.6 px,
r = 3.3 px (r / R ~ 0.07, property 1) and B = 171.7 px > 3R + r = 146.1 px (eq. 14).
Conventions: the lobe centred on lag -B carries exp(+i 2 pi Delta / lambda) (eq. 13) and is
read at the pupil coordinate x = lag + B; maps come back in metres, piston-free over the
mask.  A WFE slope s (m/m) moves the PSF by F s on the detector.
"""

import math
import warnings

import numpy as np
import pytest

from tiwfs.optics.io.frame import Frame
from tiwfs.optics.propagation.imaging import psf
from tiwfs.optics.propagation.two_arm import two_arm_pupil
from tiwfs.optics.pupil.apertures import CircularPupil, HexSegmentedPupil, hexagon, transmission
from tiwfs.optics.pupil.sampling import Geometry, Sampling
from tiwfs.optics.pupil.zernike import fit, synthesize
from tiwfs.optics.retrieval.retriever import Retrieval, Retriever

N = 512
LAM = 1.0e-6
FOCAL = 20.0
PIX = 0.01  # OTF pixel in pupil coordinates (m)
SAMPLING = Sampling.from_pupil_pixel(N, LAM, FOCAL, PIX)
R = 47.6 * PIX
r = 3.3 * PIX
B = 171.7 * PIX
GEOM = Geometry(R, r, B)
TOL = LAM / 200


def simulate(geometry=GEOM, coefficients=None, axis=None, **pupil_kwargs):
    """PSF of the two-arm pupil with a Zernike WFE (Noll coefficients in metres RMS)."""
    opd = None
    if coefficients:

        def opd(x, y):
            return synthesize(coefficients, x, y, geometry.pupil_radius)

    pupil = two_arm_pupil(N, PIX, geometry, main_opd=opd, **pupil_kwargs)
    return psf(pupil, SAMPLING, optical_axis=axis)


def inner_region(result, margin=2 * r, radius=R):
    """Pixels of the map farther than ``margin`` from the rim (the delta approximation)."""
    x, y = result.x[None, :], result.y[:, None]
    return result.mask & (x**2 + y**2 <= (radius - margin) ** 2)


def residual_rms(result, truth, region):
    d = result.wfe[region] - truth[region]
    return float(np.sqrt(np.mean((d - d.mean()) ** 2)))


def truth_on_map(result, coefficients, radius=R):
    return synthesize(coefficients, result.x[None, :], result.y[:, None], radius)


def lens_area(d, big, small):
    """Overlap area of two disks (radii big, small) whose centres are d apart."""
    d = np.asarray(d, dtype=float)
    out = np.where(d <= big - small, math.pi * small**2, 0.0)
    k = (d > big - small) & (d < big + small)
    dd = d[k]
    a1 = small**2 * np.arccos((dd**2 + small**2 - big**2) / (2 * dd * small))
    a2 = big**2 * np.arccos((dd**2 + big**2 - small**2) / (2 * dd * big))
    a3 = 0.5 * np.sqrt(
        (-dd + small + big) * (dd + small - big) * (dd - small + big) * (dd + small + big)
    )
    out[k] = a1 + a2 - a3
    return out


@pytest.fixture(scope="module")
def retriever():
    return Retriever(GEOM, SAMPLING)


# --------------------------------------------------------------------------- (1) flat lobe


@pytest.mark.parametrize("ratio", [1.0, 0.5, 2.0])
def test_flat_lobe_equals_the_discrete_cross_correlation(ratio):
    pupil = two_arm_pupil(N, PIX, GEOM, amplitude_ratio=ratio)
    # Independent hard-edged disks, origin on index n // 2, reference centred on +B; a pixel
    # centre on the rim, to rounding, is outside (docs/conventions.md §2).
    c = (np.arange(N) - N // 2) * PIX
    x, y = c[None, :], c[:, None]
    off_rim = 1 - 1e-12
    main = (x**2 + y**2 < R**2 * off_rim).astype(float)
    ref = ratio * ((x - B) ** 2 + y**2 < r**2 * off_rim).astype(float)
    np.testing.assert_array_equal(pupil.main.amplitude, main)
    np.testing.assert_array_equal(pupil.reference.amplitude, ref)
    result = Retriever(GEOM, SAMPLING).retrieve(psf(pupil, SAMPLING))
    # OTF(lag m) = sum_n a[n + m] a*[n] / sum |a|^2; the -B lobe is sum main[n + m] ref[n].
    corr = np.fft.ifft2(np.fft.fft2(main) * np.conj(np.fft.fft2(ref))).real
    lag_x = np.rint((result.x - B) / PIX).astype(int)
    lag_y = np.rint(result.y / PIX).astype(int)
    expected = corr[np.ix_(lag_y % N, lag_x % N)] / ((main**2).sum() + (ref**2).sum())
    cut = result.x[None, :] ** 2 + result.y[:, None] ** 2 <= GEOM.lobe_radius**2
    expected = np.where(cut, expected, 0.0)
    np.testing.assert_allclose(result.field.real, expected, rtol=0, atol=1e-4 * expected.max())
    assert np.abs(result.field.imag).max() < 1e-4 * expected.max()
    # At the lobe centre: C_A C / (1 + C_A^2 C), C = (sampled reference area)/(main area).
    c_area = ((ref / ratio) ** 2).sum() / (main**2).sum()
    iy, ix = np.argmin(np.abs(result.y)), np.argmin(np.abs(result.x))
    assert abs(result.x[ix]) < PIX / 2 and result.y[iy] == pytest.approx(0.0, abs=1e-12)
    assert abs(result.field[iy, ix]) == pytest.approx(
        ratio * c_area / (1 + ratio**2 * c_area), rel=1e-4
    )
    # A flat wavefront retrieves flat.
    assert np.nanmax(np.abs(result.wfe)) < 1e-5 * LAM


@pytest.mark.parametrize("ratio", [1.0, 0.5])
def test_flat_lobe_matches_eq_13_with_grey_edges(ratio):
    # Grey edges sample the disks' true areas, so C = r^2 / R^2 (eq. 8b) holds.
    result = Retriever(GEOM, SAMPLING).retrieve(simulate(amplitude_ratio=ratio, oversample=8))
    contrast = (r / R) ** 2
    iy, ix = np.argmin(np.abs(result.y)), np.argmin(np.abs(result.x))
    modulus = np.abs(result.field)
    assert modulus[iy, ix] == pytest.approx(ratio * contrast / (1 + ratio**2 * contrast), rel=2e-2)
    # Profile through the lobe: the normalised disk-disk overlap (lens area / pi r^2).
    profile = modulus[iy] / modulus[iy, ix]
    analytic = lens_area(np.abs(result.x), R, r) / (math.pi * r**2)
    assert np.abs(profile - analytic).max() < 1.5e-2
    # Lobe centroid at pupil (0, 0), i.e. the lobe peak sits on lag -B.
    xx, yy = np.meshgrid(result.x, result.y)
    assert (modulus * xx).sum() / modulus.sum() == pytest.approx(0.0, abs=1e-2 * PIX)
    assert (modulus * yy).sum() / modulus.sum() == pytest.approx(0.0, abs=1e-2 * PIX)
    # Quality map: 1 on the plateau, falling to 0 at R + r.
    assert result.modulus.max() == 1.0
    assert result.modulus[iy, ix] == pytest.approx(1.0, abs=1e-3)


def test_map_grid_and_retrieval_fields(retriever):
    result = retriever.retrieve(simulate(coefficients={4: 0.1 * LAM}))
    assert isinstance(result, Retrieval)
    assert result.method == "plain" and result.wavelength == LAM
    assert result.pixel == pytest.approx(PIX, rel=1e-12)
    np.testing.assert_allclose(np.diff(result.x), PIX, rtol=1e-9)
    np.testing.assert_allclose(np.diff(result.y), PIX, rtol=1e-9)
    # Mask = main pupil (radius R around the map origin); NaN outside; piston-free inside.
    x, y = result.x[None, :], result.y[:, None]
    np.testing.assert_array_equal(result.mask, x**2 + y**2 <= R**2)
    assert np.isnan(result.wfe[~result.mask]).all()
    assert np.isfinite(result.wfe[result.mask]).all()
    assert abs(result.wfe[result.mask].mean()) < 1e-12 * LAM
    # The lobe is zero outside the R + r cut.
    assert np.all(result.field[x**2 + y**2 > GEOM.lobe_radius**2] == 0)
    # Map centre: the 0-based (fractional) position of the pupil origin.
    cy, cx = result.center
    assert result.x[0] + cx * PIX == pytest.approx(0.0, abs=1e-12)
    assert result.y[0] + cy * PIX == pytest.approx(0.0, abs=1e-12)
    assert cx % 1 == pytest.approx(0.3, abs=1e-9)  # B = 171.7 px: fractional origin


# --------------------------------------------------------------------------- (2) Zernikes


@pytest.mark.parametrize(
    "coefficients",
    [
        {4: 0.1 * LAM},  # defocus
        {5: 0.1 * LAM},  # oblique astigmatism
        {6: -0.1 * LAM},  # vertical astigmatism
        {7: 0.1 * LAM},  # vertical coma
        {8: 0.1 * LAM},  # horizontal coma
        {2: 0.05 * LAM, 3: -0.05 * LAM, 4: 0.06 * LAM, 6: 0.05 * LAM, 8: -0.04 * LAM},
    ],
    ids=["Z4", "Z5", "Z6", "Z7", "Z8", "mix"],
)
def test_zernike_modes_are_retrieved(retriever, coefficients):
    result = retriever.retrieve(simulate(coefficients=coefficients))
    region = inner_region(result)
    assert residual_rms(result, truth_on_map(result, coefficients), region) < TOL
    assert result.unwrap == "none"  # 0.1 wave RMS needs no unwrapping


# --------------------------------------------------------------------------- (3) signs


def test_positive_defocus_is_retrieved_positive(retriever):
    a = 0.2 * LAM  # WFE = +a rho^2: the edge lags the centre

    def defocus(x, y):
        return a * (x**2 + y**2) / R**2

    pupil = two_arm_pupil(N, PIX, GEOM, main_opd=defocus)
    result = retriever.retrieve(psf(pupil, SAMPLING))
    region = inner_region(result)
    x, y = result.x[None, :], result.y[:, None]
    rho = np.broadcast_to(np.hypot(x, y) / R, result.wfe.shape)
    assert result.wfe[region & (rho < 0.1)].mean() < result.wfe[region & (rho > 0.8)].mean()
    # rho^2 = (Z4 / sqrt(3) + 1) / 2 exactly: the Z4 coefficient is +a / (2 sqrt(3)).
    coefficients = fit(result.wfe, region, x, y, R, [1, 4])
    assert coefficients[1] == pytest.approx(a / (2 * math.sqrt(3)), rel=1e-2)


def test_tilt_moves_the_psf_towards_plus_x_by_f_times_slope():
    # Main pupil alone: a WFE slope s = 3 p / F shifts the image by F s = 3 pixels to +x'.
    s = 3 * SAMPLING.pixel_pitch / FOCAL
    geometry = Geometry(R, r, B)
    flat = two_arm_pupil(N, PIX, geometry, amplitude_ratio=1e-6)
    tilted = two_arm_pupil(N, PIX, geometry, main_opd=lambda x, y: s * x, amplitude_ratio=1e-6)
    i0, i1 = psf(flat, SAMPLING), psf(tilted, SAMPLING)
    c = N // 2
    assert np.unravel_index(i0.argmax(), i0.shape) == (c, c)
    assert np.unravel_index(i1.argmax(), i1.shape) == (c, c + 3)
    np.testing.assert_allclose(i1, np.roll(i0, 3, axis=1), rtol=0, atol=1e-5 * i0.max())


@pytest.mark.parametrize(("sx", "sy"), [(2e-7, 0.0), (0.0, -1.5e-7), (1e-7, 1e-7)])
def test_tilt_is_retrieved_as_its_slope(retriever, sx, sy):
    pupil = two_arm_pupil(N, PIX, GEOM, main_opd=lambda x, y: sx * x + sy * y)
    result = retriever.retrieve(psf(pupil, SAMPLING))
    region = inner_region(result)
    x, y = np.broadcast_arrays(result.x[None, :], result.y[:, None])
    design = np.stack([np.ones(region.sum()), x[region], y[region]], axis=1)
    _, gx, gy = np.linalg.lstsq(design, result.wfe[region], rcond=None)[0]
    assert gx == pytest.approx(sx, abs=1e-3 * 2e-7)
    assert gy == pytest.approx(sy, abs=1e-3 * 2e-7)


# --------------------------------------------------------------------------- (4) baseline


SMOOTH = {2: 0.1 * LAM, 3: -0.08 * LAM, 4: 0.1 * LAM, 6: -0.08 * LAM, 10: 0.06 * LAM}


def test_fractional_oblique_baseline_has_exact_map_coordinates():
    # B = 172.37 OTF pixels at 30 deg: neither projection is a whole number of pixels.
    geometry = Geometry(R, r, 172.37 * PIX, math.radians(30))
    bx, by = geometry.baseline_vector
    result = Retriever(geometry, SAMPLING).retrieve(simulate(geometry, SMOOTH))
    # The lobe at integer lag m shows the pupil at m * pixel + B.
    lag_x, lag_y = (result.x - bx) / PIX, (result.y - by) / PIX
    np.testing.assert_allclose(lag_x, np.rint(lag_x), atol=1e-9)
    np.testing.assert_allclose(lag_y, np.rint(lag_y), atol=1e-9)
    assert abs(bx / PIX % 1 - 0.5) < 0.49 and abs(by / PIX % 1 - 0.5) < 0.49  # fractional
    # The map covers the whole main pupil: R + r around the origin.
    assert result.x.min() <= -R and result.x.max() >= R
    assert result.y.min() <= -R and result.y.max() >= R
    region = inner_region(result)
    assert residual_rms(result, truth_on_map(result, SMOOTH), region) < TOL


def test_fractional_baseline_gives_no_spurious_tilt():
    # A coordinate error dx turns defocus c Z4 into a tilt 2 sqrt(3) c dx / R of Z2: 0.37 px
    # would give 8e-3 wave for c = 0.3 wave.  Exact coordinates leave none.
    geometry = Geometry(R, r, 172.37 * PIX, math.radians(30))
    c = 0.3 * LAM
    result = Retriever(geometry, SAMPLING).retrieve(simulate(geometry, {4: c}, oversample=4))
    region = inner_region(result)
    x, y = result.x[None, :], result.y[:, None]
    _, z2, z3, z4 = fit(result.wfe, region, x, y, R, [1, 2, 3, 4])
    assert z4 == pytest.approx(c, rel=2e-2)
    assert abs(z2) < 1e-3 * LAM and abs(z3) < 1e-3 * LAM
    assert 2 * math.sqrt(3) * c * 0.37 * PIX / R > 8e-3 * LAM


@pytest.mark.parametrize("angle", [0.0, 90.0, 180.0, 250.0, -30.0])
def test_any_baseline_direction_retrieves_the_same_wavefront(angle):
    # Covers lobes on both sides of the real FFT's half plane (conjugated columns).
    geometry = Geometry(R, r, B, math.radians(angle))
    result = Retriever(geometry, SAMPLING).retrieve(simulate(geometry, SMOOTH))
    assert residual_rms(result, truth_on_map(result, SMOOTH), inner_region(result)) < TOL


def test_oblique_baseline_beyond_the_half_width_but_inside_the_box():
    # |B| + R + r = 2.65 m > 2.55 m, yet each projection fits: the per-axis check is right.
    geometry = Geometry(R, r, 2.14, math.radians(45))
    result = Retriever(geometry, SAMPLING).retrieve(simulate(geometry, SMOOTH))
    assert residual_rms(result, truth_on_map(result, SMOOTH), inner_region(result)) < TOL


# --------------------------------------------------------------------------- (5) optical axis


AXIS = (256.3, 255.6)


def test_fractional_optical_axis_retrieves_the_centred_map(retriever):
    centred = retriever.retrieve(simulate(coefficients=SMOOTH))
    shifted = Retriever(GEOM, SAMPLING, optical_axis=AXIS).retrieve(
        simulate(coefficients=SMOOTH, axis=AXIS)
    )
    np.testing.assert_array_equal(shifted.mask, centred.mask)
    np.testing.assert_allclose(shifted.wfe, centred.wfe, rtol=0, atol=1e-4 * LAM)


def test_wrong_optical_axis_gives_the_matching_tilt(retriever):
    centred = retriever.retrieve(simulate(coefficients=SMOOTH))
    wrong = retriever.retrieve(simulate(coefficients=SMOOTH, axis=AXIS))  # assumes n // 2
    diff = wrong.wfe - centred.wfe
    region = inner_region(wrong)
    x, y = np.broadcast_arrays(wrong.x[None, :], wrong.y[:, None])
    design = np.stack([np.ones(region.sum()), x[region], y[region]], axis=1)
    _, gx, gy = np.linalg.lstsq(design, diff[region], rcond=None)[0]
    # An image displaced by (dy, dx) pixels reads as a WFE slope (dx, dy) p / F.
    dy, dx = AXIS[0] - N // 2, AXIS[1] - N // 2
    assert gx == pytest.approx(dx * SAMPLING.pixel_pitch / FOCAL, rel=1e-2)
    assert gy == pytest.approx(dy * SAMPLING.pixel_pitch / FOCAL, rel=1e-2)


# --------------------------------------------------------------------------- (6) unwrapping


def test_three_wave_wavefront_is_unwrapped():
    coefficients = {4: 0.6 * LAM, 6: 0.35 * LAM}
    frame = simulate(coefficients=coefficients)
    result = Retriever(GEOM, SAMPLING, unwrap="auto").retrieve(frame)
    truth = truth_on_map(result, coefficients)
    assert np.ptp(truth[result.mask]) > 2.8 * LAM
    assert result.unwrap in ("quality", "least-squares")
    region = inner_region(result)
    assert residual_rms(result, truth, region) < LAM / 100
    # Explicit least squares agrees; no unwrapping is wrong by whole waves.
    squares = Retriever(GEOM, SAMPLING, unwrap="least-squares").retrieve(frame)
    assert squares.unwrap == "least-squares"
    assert residual_rms(squares, truth, region) < LAM / 100
    wrapped = Retriever(GEOM, SAMPLING, unwrap="none").retrieve(frame)
    assert wrapped.unwrap == "none"
    assert residual_rms(wrapped, truth, region) > LAM / 10
    assert np.nanmax(wrapped.wfe) - np.nanmin(wrapped.wfe) <= LAM * (1 + 1e-6)


# --------------------------------------------------------------------------- segments


def test_segment_pistons_are_retrieved():
    # Henault 2005 case 3: a 7-segment mirror with pistons; direct phase, no derivatives.
    segments = HexSegmentedPupil.inscribed(R, 1, gap=0.5 * PIX)
    pistons = np.array([0.0, 0.05, -0.08, 0.12, -0.03, 0.07, -0.1]) * LAM
    pupil = two_arm_pupil(
        N,
        PIX,
        GEOM,
        main_aperture=segments,
        main_opd=lambda x, y: segments.segment_opd(x, y, pistons),
    )
    result = Retriever(GEOM, SAMPLING, support=segments).retrieve(psf(pupil, SAMPLING))
    x, y = np.broadcast_arrays(result.x[None, :], result.y[:, None])
    np.testing.assert_array_equal(result.mask, segments.inside(x, y))
    means = np.array(
        [
            result.wfe[hexagon(x, y, segments.flat_to_flat - 4 * r, (cx, cy))].mean()
            for cx, cy in segments.centres
        ]
    )
    np.testing.assert_allclose(means - means.mean(), pistons - pistons.mean(), atol=1e-4 * LAM)


# --------------------------------------------------------------------------- (7) bad input


@pytest.mark.parametrize("bad", [np.nan, np.inf, -np.inf])
def test_non_finite_frame_is_rejected(retriever, bad):
    frame = simulate()
    frame[10, 20] = bad
    with pytest.raises(ValueError, match=r"non-finite.*\[y=10, x=20\]"):
        retriever.retrieve(frame)


def test_inf_and_minus_inf_together_are_rejected(retriever):
    frame = simulate()
    frame[3, 4], frame[5, 6] = np.inf, -np.inf  # the frame sum is NaN, not inf
    with warnings.catch_warnings(), pytest.raises(ValueError, match="2 non-finite"):
        warnings.simplefilter("ignore", RuntimeWarning)
        retriever.retrieve(frame)


@pytest.mark.parametrize("shape", [(N, N + 2), (N - 2, N - 2), (N,)])
def test_wrong_frame_shape_is_rejected(retriever, shape):
    with pytest.raises(ValueError, match="shape"):
        retriever.retrieve(np.ones(shape))


@pytest.mark.parametrize("value", [0.0, -1.0])
def test_dark_frame_is_rejected(retriever, value):
    with pytest.raises(ValueError, match="holds no light"):
        retriever.retrieve(np.full((N, N), value))


def test_overlapping_lobes_are_rejected():
    overlap = Geometry(R, r, 3 * R + r)
    with pytest.raises(ValueError, match=r"3R \+ r"):
        Retriever(overlap, SAMPLING)
    with pytest.warns(UserWarning, match="overlaps"):
        Retriever(overlap, SAMPLING, allow_overlap=True)


def test_aliasing_lobe_is_rejected():
    with pytest.raises(ValueError, match="alias"):
        Retriever(Geometry(R, r, 2.1), SAMPLING)  # 2.1 + 0.509 > 2.55 m


def test_unknown_unwrap_method_is_rejected():
    with pytest.raises(ValueError, match="unwrap must be one of"):
        Retriever(GEOM, SAMPLING, unwrap="goldstein")


def test_empty_support_is_rejected():
    far = CircularPupil(R, center=(10 * R, 0.0))
    with pytest.raises(ValueError, match="support is empty"):
        Retriever(GEOM, SAMPLING, support=far)


@pytest.mark.parametrize("axis", [(-0.6, 256.0), (256.0, 511.6), (600.0, 0.0)])
def test_optical_axis_off_the_frame_is_rejected(axis):
    with pytest.raises(ValueError, match="optical axis .* lies outside the frame"):
        Retriever(GEOM, SAMPLING, optical_axis=axis)


def test_integer_frame_is_accepted(retriever):
    # Counts (integers) retrieve the same map as the float frame, to the quantisation.
    frame = simulate(coefficients=SMOOTH)
    counts = np.rint(frame / frame.max() * 1e8).astype(np.int64)
    a, b = retriever.retrieve(frame), retriever.retrieve(counts)
    np.testing.assert_allclose(b.wfe, a.wfe, rtol=0, atol=2e-3 * LAM)


# --------------------------------------------------------------------------- (8) Frame only


@pytest.mark.parametrize("axis", [None, AXIS])
def test_retriever_built_from_the_frame_alone(axis):
    data = simulate(coefficients=SMOOTH, axis=axis)
    crpix = None if axis is None else (axis[1] + 1, axis[0] + 1)  # FITS: 1-based (x, y)
    frame = Frame(data, LAM, FOCAL, SAMPLING.pixel_pitch, GEOM, crpix=crpix)
    from_frame = Retriever.for_frame(frame)
    assert from_frame.optical_axis == pytest.approx(axis or (N // 2, N // 2))
    result = from_frame.retrieve(frame)
    explicit = Retriever(GEOM, SAMPLING, optical_axis=axis).retrieve(data)
    np.testing.assert_array_equal(result.wfe, explicit.wfe)
    assert residual_rms(result, truth_on_map(result, SMOOTH), inner_region(result)) < TOL
    # Options pass through.
    assert Retriever.for_frame(frame, unwrap="none").retrieve(frame).unwrap == "none"


def test_retriever_does_not_need_the_pupil_sampling():
    # Built before any pupil exists, reused on frames of different wavefronts.
    ret = Retriever(GEOM, SAMPLING)
    for coefficients in ({4: 0.1 * LAM}, {8: -0.1 * LAM}):
        result = ret.retrieve(simulate(coefficients=coefficients))
        assert residual_rms(result, truth_on_map(result, coefficients), inner_region(result)) < TOL


def test_grey_reference_does_not_bias_the_retrieval(retriever):
    # Anti-aliased arms (the instrument's real, continuous pupils) retrieve the same way.
    x = (np.arange(N) - N // 2) * PIX
    main = transmission(CircularPupil(R), x[None, :], x[:, None], PIX, 4)
    assert main.sum() * PIX**2 == pytest.approx(math.pi * R**2, rel=1e-3)
    result = retriever.retrieve(simulate(coefficients=SMOOTH, oversample=4))
    assert residual_rms(result, truth_on_map(result, SMOOTH), inner_region(result)) < TOL


@pytest.mark.parametrize("axis", [(-0.5, 256.0), (256.0, 511.5)])
def test_optical_axis_on_the_outer_pixel_edge_is_accepted(axis):
    # Frame CRPIX runs from 0.5 to n + 0.5 (1-based), i.e. -0.5 to n - 0.5 here.
    Retriever(GEOM, SAMPLING, optical_axis=axis)


def test_a_frame_brings_its_recorded_support_unless_one_is_given():
    from tiwfs.optics.pupil.support import PupilSupport

    support = PupilSupport(obscuration=0.4, spiders=3, spider_width=0.05)
    frame = Frame(np.ones((N, N)), LAM, FOCAL, SAMPLING.pixel_pitch, GEOM, support=support)
    recorded = Retriever.for_frame(frame, unwrap="none")
    explicit = Retriever(GEOM, SAMPLING, support=support.aperture(R), unwrap="none")
    np.testing.assert_array_equal(recorded.mask, explicit.mask)
    assert recorded.mask.sum() < Retriever(GEOM, SAMPLING).mask.sum()  # not a clear disk
    given = Retriever.for_frame(frame, support=CircularPupil(R), unwrap="none")
    np.testing.assert_array_equal(given.mask, Retriever(GEOM, SAMPLING).mask)
