"""The FFT path's pruned transform (support box's columns, then every row) against transforms
it does not share code with: a direct DFT of eq. 2, numpy's unpruned ``fft2`` of the whole
field in double precision, and Parseval; and the single-precision pupil field against the
double-precision one."""

import numpy as np
import pytest

from tiwfs.analysis.paper.cases import CASES, build_input
from tiwfs.optics.propagation import fourier
from tiwfs.optics.propagation.forward import ForwardModel
from tiwfs.optics.propagation.fourier import (
    FocalPropagator,
    LitColumns,
    even_blocks,
    lit_runs,
    support_slices,
)
from tiwfs.optics.propagation.two_arm import two_arm_pupil

LAM, FOCAL, PIX = 1.0e-6, 20.0, 0.01


def direct_field(field: np.ndarray, axis: tuple[float, float]) -> np.ndarray:
    """``sum_n a_n exp(-2 pi i (k - c)(n - N//2) / N)``, summed term by term in double
    precision (eq. 2, unnormalised)."""
    ny, nx = field.shape
    ey = np.exp(-2j * np.pi * np.outer(np.arange(ny) - axis[0], np.arange(ny) - ny // 2) / ny)
    ex = np.exp(-2j * np.pi * np.outer(np.arange(nx) - nx // 2, np.arange(nx) - axis[1]) / nx)
    return ey @ field @ ex


def direct_intensity(field: np.ndarray, axis: tuple[float, float]) -> np.ndarray:
    """``|direct_field|^2 / N^2`` (eq. 2 with the Parseval normalisation)."""
    return np.abs(direct_field(field, axis)) ** 2 / field.size


@pytest.mark.parametrize("workers", [1, 2, 3])
@pytest.mark.parametrize("gap", [None, slice(2, 6)])
@pytest.mark.parametrize("axis", [(32.0, 32.0), (29.3, 40.7)])
def test_pruned_transform_equals_a_direct_dft(axis, gap, workers, monkeypatch):
    # A frame this small runs on one thread unless every pixel is worth a thread.
    monkeypatch.setattr(fourier, "PIXELS_PER_THREAD", 1)
    n = 64
    rng = np.random.default_rng(3)
    field = np.zeros((n, n), dtype=complex)
    # An off-centre box, taller than wide, so that both stages' pruning is exercised; with a
    # gap of dark columns inside it (two arms), which the column pass skips.
    box = (slice(5, 26), slice(37, 46))
    field[box] = rng.standard_normal((21, 9)) + 1j * rng.standard_normal((21, 9))
    if gap is not None:
        field[box][:, gap] = 0
    assert support_slices(field) == box
    pitch = LAM * FOCAL / (n * PIX)
    prop = FocalPropagator((n, n), PIX, LAM, FOCAL, (n, n), pitch, axis, box, workers)
    assert prop.threads == workers
    assert prop.uses_fft and prop.dtype == np.complex64
    image = prop.intensity(field[box])
    expected = direct_intensity(field, axis)
    assert image.dtype == np.float32
    np.testing.assert_allclose(image, expected, rtol=0, atol=2e-6 * expected.max())
    # Parseval: the detector catches the whole field.
    assert image.sum(dtype=np.float64) == pytest.approx((np.abs(field) ** 2).sum(), rel=1e-6)
    # The complex field too, its phase included (the pupil origin's phase factor applied).
    expected_field = direct_field(field, axis)
    np.testing.assert_allclose(
        prop.field(field), expected_field, rtol=0, atol=2e-6 * np.abs(expected_field).max()
    )


def test_table1_case1_frame_equals_the_unpruned_double_precision_fft2():
    case = CASES[0]
    sampling = case.sampling
    pupil = two_arm_pupil(
        sampling.n, case.pupil_pixel, case.geometry, main_opd=build_input(case).wfe
    )
    image = ForwardModel(sampling).intensity(pupil)
    n = sampling.n
    # The optical axis on index n // 2: fftshift of the transform of the ifftshifted field.
    field = pupil.field(sampling.wavelength)
    unpruned = np.abs(np.fft.fftshift(np.fft.fft2(np.fft.ifftshift(field)))) ** 2 / n**2
    assert image.dtype == np.float32
    np.testing.assert_allclose(image, unpruned, rtol=0, atol=1e-6 * unpruned.max())
    energy = (np.abs(field) ** 2).sum()
    assert image.sum(dtype=np.float64) == pytest.approx(energy, rel=1e-6)


def test_single_precision_field_keeps_its_phase_over_many_waves():
    case = CASES[0]
    pupil = two_arm_pupil(
        case.sampling.n,
        case.pupil_pixel,
        case.geometry,
        # ~300 waves of tilt across the pupil: a float32 phase unreduced would lose 1e-5 rad.
        main_opd=lambda x, y: 3e-4 * x / case.geometry.pupil_radius,
    ).cropped()
    double = pupil.field(LAM)
    single = pupil.field(LAM, dtype=np.complex64)
    assert single.dtype == np.complex64
    np.testing.assert_allclose(single, double, rtol=0, atol=5e-7)


def test_lit_runs_are_the_runs_of_true_entries():
    lit = np.array([1, 1, 0, 0, 1, 0, 1, 1, 1], dtype=bool)
    assert lit_runs(lit) == [slice(0, 2), slice(4, 5), slice(6, 9)]
    assert lit_runs(np.zeros(4, dtype=bool)) == []
    assert lit_runs(np.ones(3, dtype=bool)) == [slice(0, 3)]


def test_even_blocks_cover_the_range_in_order_with_sizes_one_apart():
    for count, parts in [(1024, 2), (10, 3), (5, 8), (7, 1)]:
        blocks = even_blocks(count, parts)
        assert len(blocks) == min(count, parts)
        assert blocks[0].start == 0 and blocks[-1].stop == count
        assert all(a.stop == b.start for a, b in zip(blocks[:-1], blocks[1:], strict=True))
        sizes = [b.stop - b.start for b in blocks]
        assert max(sizes) - min(sizes) <= 1 and min(sizes) >= 1


def test_frames_of_two_boxes_sharing_a_threads_blocks_do_not_mix():
    """Two propagators whose lit columns fill blocks of the same shape, their boxes on other
    rows, called in turn on one thread: each frame is still its own field's direct DFT (a
    block another frame wrote must not leak into this one)."""
    n = 64
    rng = np.random.default_rng(8)
    pitch = LAM * FOCAL / (n * PIX)
    frames = {}
    for rows in (slice(4, 20), slice(30, 50)):
        box = (rows, slice(10, 22))
        field = np.zeros((n, n), dtype=complex)
        field[box] = rng.standard_normal((rows.stop - rows.start, 12)) + 1j
        prop = FocalPropagator((n, n), PIX, LAM, FOCAL, (n, n), pitch, None, box, workers=1)
        frames[rows.start] = (prop, field, box)
    for start in (4, 30, 4, 30):
        prop, field, box = frames[start]
        expected = direct_intensity(field, (n // 2, n // 2))
        np.testing.assert_allclose(
            prop.intensity(field[box]), expected, rtol=0, atol=2e-6 * expected.max()
        )


def test_a_small_frame_runs_on_one_thread_a_large_one_on_several():
    small = FocalPropagator((256, 256), PIX, LAM, FOCAL, (256, 256), 1e-5, workers=2)
    large = FocalPropagator((1024, 1024), PIX, LAM, FOCAL, (1024, 1024), 1e-5, workers=2)
    assert small.threads == 1 and large.threads == 2


def test_lit_columns_place_each_run_side_by_side_and_back_on_the_detector():
    lit = np.zeros(12, dtype=bool)
    lit[[1, 2, 3, 7, 10, 11]] = True
    columns = LitColumns.of(lit, offset=100)
    np.testing.assert_array_equal(columns.indices, [1, 2, 3, 7, 10, 11])
    assert columns.placement == (
        (slice(0, 3), slice(101, 104)),
        (slice(3, 4), slice(107, 108)),
        (slice(4, 6), slice(110, 112)),
    )


def test_table1_case1_frame_and_field_are_the_same_bits_for_any_thread_count():
    case = CASES[0]
    sampling = case.sampling
    pupil = two_arm_pupil(
        sampling.n, case.pupil_pixel, case.geometry, main_opd=build_input(case).wfe
    )
    cropped = pupil.cropped()
    images, fields = [], []
    for workers in (1, 2, 3, -1):
        model = ForwardModel(sampling, optical_axis=(511.3, 513.6), workers=workers)
        images.append(model.intensity(cropped))
        propagator = model.propagators(cropped.grid, cropped.region)[0]
        fields.append(propagator.field(pupil.field(sampling.wavelength)))
    for image, field in zip(images[1:], fields[1:], strict=True):
        assert np.array_equal(image, images[0]) and np.array_equal(field, fields[0])


@pytest.mark.parametrize("shape", [(12, 40), (40, 12)])
def test_mft_of_a_wide_or_tall_box_is_the_direct_fourier_sum(shape):
    """Whichever way the MFT associates its two products (the cheaper first: a box wider
    than tall, the two arms side by side, transforms its rows first), its field is eq. 2's
    sum written out pixel by pixel, in double precision."""
    n, pitch_factor, rows, cols = 64, 0.7, *shape
    rng = np.random.default_rng(4)
    support = (slice(10, 10 + rows), slice(5, 5 + cols))
    field = np.zeros((n, n), complex)
    field[support] = rng.normal(size=shape) + 1j * rng.normal(size=shape)
    pixel, wavelength, focal = 0.01, 1e-6, 20.0
    pitch = pitch_factor * wavelength * focal / (n * pixel)  # not the FFT's scale: the MFT
    propagator = FocalPropagator((n, n), pixel, wavelength, focal, (n, n), pitch,
                                 support=support, dtype=np.complex128)  # fmt: skip
    assert not propagator.uses_fft
    u = (np.arange(n) - n // 2) * pitch / (wavelength * focal)  # cycles per metre
    x = (np.arange(n) - n // 2) * pixel
    kernel = np.exp(-2j * np.pi * np.outer(u, x))
    direct = kernel @ field @ kernel.T
    np.testing.assert_allclose(
        propagator.field(field), direct, rtol=0, atol=1e-10 * np.abs(direct).max()
    )
