"""Tests of tiwfs.optics.retrieval.unwrap against known smooth phase maps wrapped with np.angle."""

import numpy as np
import pytest
from scipy import ndimage

from tiwfs.optics.retrieval.unwrap import (
    has_phase_jumps,
    unwrap,
    unwrap_least_squares,
    unwrap_quality,
)

N = 129
UNWRAPPERS = [unwrap_quality, unwrap_least_squares]


def wrap(phi: np.ndarray) -> np.ndarray:
    return np.angle(np.exp(1j * phi))


def pupil_coordinates(n: int = N) -> tuple[np.ndarray, np.ndarray]:
    """Normalised ``(y, x)`` coordinates, radius 1 at the edge of the n-pixel disk."""
    half = (n - 1) / 2
    y, x = (np.mgrid[0:n, 0:n] - half) / half
    return y, x


def disk(n: int = N) -> np.ndarray:
    y, x = pupil_coordinates(n)
    return x**2 + y**2 <= 1.0


def zernike_map() -> np.ndarray:
    """Defocus + astigmatism + coma, about 5 waves peak-to-valley over the disk."""
    y, x = pupil_coordinates()
    r2 = x**2 + y**2
    waves = 1.4 * (2 * r2 - 1) + 1.0 * (x**2 - y**2) + 0.8 * (3 * r2 - 2) * x
    return 2 * np.pi * waves


def smooth_random_map(seed: int, waves_ptv: float = 5.0) -> np.ndarray:
    """Gaussian-filtered white noise scaled to ``waves_ptv`` waves peak-to-valley."""
    noise = np.random.default_rng(seed).standard_normal((N, N))
    smooth = ndimage.gaussian_filter(noise, sigma=12.0, mode="wrap")
    return 2 * np.pi * waves_ptv * (smooth - smooth.mean()) / np.ptp(smooth[disk()])


def annulus_with_spiders() -> np.ndarray:
    """Annulus (30 % obscuration) cut by four 3-pixel spider vanes into four regions."""
    y, x = pupil_coordinates()
    r2 = x**2 + y**2
    half_vane = 1.5 / ((N - 1) / 2)
    spiders = (np.abs(x - y) < half_vane * np.sqrt(2)) | (np.abs(x + y) < half_vane * np.sqrt(2))
    return (r2 <= 1.0) & (r2 >= 0.3**2) & ~spiders


def max_error_per_region(result: np.ndarray, truth: np.ndarray, mask: np.ndarray) -> float:
    """Largest ``|result - truth - 2 pi k|``, with the best integer ``k`` for each region."""
    labels, count = ndimage.label(mask)
    worst = 0.0
    for region in range(1, count + 1):
        diff = (result - truth)[labels == region]
        k = np.round(diff.mean() / (2 * np.pi))
        worst = max(worst, float(np.abs(diff - 2 * np.pi * k).max()))
    return worst


def assert_level_convention(result: np.ndarray, mask: np.ndarray) -> None:
    """NaN outside the mask, finite inside, each region's mean in (-pi, pi].

    The interval ends hold to rounding only: a region whose mean is exactly an odd multiple
    of pi may come back at either end.
    """
    assert np.isnan(result[~mask]).all()
    assert np.isfinite(result[mask]).all()
    labels, count = ndimage.label(mask)
    for region in range(1, count + 1):
        mean = result[labels == region].mean()
        assert -np.pi - 1e-12 < mean <= np.pi + 1e-12


def assert_congruent(result: np.ndarray, wrapped: np.ndarray, mask: np.ndarray) -> None:
    """``result - wrapped`` is an integer number of 2 pi turns to rounding precision."""
    turns = (result - wrapped)[mask] / (2 * np.pi)
    np.testing.assert_allclose(turns, np.round(turns), rtol=0, atol=1e-13)


def assert_unwraps(
    result: np.ndarray, truth: np.ndarray, mask: np.ndarray, wrapped: np.ndarray | None = None
) -> None:
    """``result`` is ``truth`` up to 2 pi per region, at the level convention, and congruent
    with ``wrapped`` when given."""
    assert max_error_per_region(result, truth, mask) < 1e-9
    assert_level_convention(result, mask)
    if wrapped is not None:
        assert_congruent(result, wrapped, mask)


TRUTHS = {"zernike": zernike_map(), "random-0": smooth_random_map(0)}


@pytest.mark.parametrize("name", sorted(TRUTHS))
def test_truth_maps_need_unwrapping_but_are_unwrappable(name):
    truth, mask = TRUTHS[name], disk()
    assert 4.5 < np.ptp(truth[mask]) / (2 * np.pi) < 5.5
    steps_x = np.abs(np.diff(truth, axis=1))[mask[:, 1:] & mask[:, :-1]]
    steps_y = np.abs(np.diff(truth, axis=0))[mask[1:, :] & mask[:-1, :]]
    assert max(steps_x.max(), steps_y.max()) < np.pi / 2


@pytest.mark.parametrize("name", sorted(TRUTHS))
@pytest.mark.parametrize("method", UNWRAPPERS, ids=lambda f: f.__name__)
def test_recovers_truth_on_disk(method, name):
    truth, mask = TRUTHS[name], disk()
    wrapped = wrap(truth)
    result = method(wrapped, mask)
    assert_unwraps(result, truth, mask, wrapped)


@pytest.mark.parametrize("method", UNWRAPPERS, ids=lambda f: f.__name__)
def test_annulus_with_spiders_unwraps_each_region(method):
    mask = annulus_with_spiders()
    assert ndimage.label(mask)[1] == 4
    truth = zernike_map()
    wrapped = np.where(mask, wrap(truth), np.nan)  # NaN outside the mask must be ignored
    result = method(wrapped, mask)
    assert_unwraps(result, truth, mask, wrapped)


@pytest.mark.parametrize("method", UNWRAPPERS, ids=lambda f: f.__name__)
def test_full_rectangle(method):
    truth = smooth_random_map(1)
    mask = np.ones((N, N), dtype=bool)
    result = method(wrap(truth), mask)
    assert_unwraps(result, truth, mask)


def test_methods_agree_exactly():
    mask = annulus_with_spiders()
    wrapped = wrap(smooth_random_map(2))
    np.testing.assert_allclose(
        unwrap_quality(wrapped, mask)[mask], unwrap_least_squares(wrapped, mask)[mask], atol=1e-9
    )


def test_least_squares_with_weights():
    truth, mask = zernike_map(), disk()
    weights = np.random.default_rng(3).uniform(0.1, 1.0, mask.shape)
    result = unwrap_least_squares(wrap(truth), mask, weights=weights)
    assert_unwraps(result, truth, mask)


def test_least_squares_result_is_congruent_when_ls_is_not_exact():
    # Noise makes the wrapped gradients inconsistent (residues), so the raw LS map is not
    # congruent; the returned one must still re-wrap to the input.
    mask = disk()
    noisy = wrap(zernike_map() + np.random.default_rng(4).normal(0.0, 0.8, mask.shape))
    result = unwrap_least_squares(noisy, mask)
    assert_congruent(result, noisy, mask)
    assert_level_convention(result, mask)


def test_two_regions_are_unwrapped_independently():
    y, x = pupil_coordinates()
    mask = ((x + 0.5) ** 2 + y**2 <= 0.4**2) | ((x - 0.5) ** 2 + y**2 <= 0.4**2)
    truth = 2 * np.pi * 3.0 * (x + 0.3 * y)  # 2.4 waves across each disk, levels far apart
    # Adding 2 pi to one region leaves the wrapped map, hence the result, unchanged: the
    # relative level of separate regions is not recoverable.
    shifted = truth + np.where(x > 0, 2 * np.pi, 0.0)
    for method in UNWRAPPERS:
        result = method(wrap(truth), mask)
        assert_unwraps(result, truth, mask)
        np.testing.assert_allclose(method(wrap(shifted), mask)[mask], result[mask], atol=1e-12)


def test_single_pixel_regions_keep_their_wrapped_value():
    mask = np.zeros((5, 5), dtype=bool)
    mask[1, 1] = mask[3, 3] = True
    phase = np.full((5, 5), 2.5)
    for method in UNWRAPPERS:
        np.testing.assert_array_equal(method(phase, mask)[mask], [2.5, 2.5])


def test_has_phase_jumps():
    mask = disk()
    assert has_phase_jumps(wrap(zernike_map()), mask)
    assert not has_phase_jumps(0.3 * zernike_map() / np.ptp(zernike_map()[mask]), mask)
    # A jump between the two halves counts only when both sides of it are valid.
    step = np.where(np.arange(8) < 4, -3.0, 3.0)[None, :].repeat(8, axis=0)
    full = np.ones((8, 8), dtype=bool)
    assert has_phase_jumps(step, full)
    gap = full.copy()
    gap[:, 4] = False
    assert not has_phase_jumps(step, gap)


def test_auto_skips_maps_without_jumps():
    mask = disk()
    small = 0.9 * np.pi * zernike_map() / np.ptp(zernike_map()[mask])  # under pi PTV
    result, used = unwrap(small, mask)
    assert used == "none"
    np.testing.assert_array_equal(result[mask], small[mask])
    assert np.isnan(result[~mask]).all()


def test_auto_unwraps_maps_with_jumps():
    truth, mask = zernike_map(), disk()
    result, used = unwrap(wrap(truth), mask, method="auto")
    assert used == "quality"
    np.testing.assert_array_equal(result, unwrap_quality(wrap(truth), mask))


@pytest.mark.parametrize("method", ["quality", "least-squares", "none"])
def test_explicit_method_is_reported(method):
    truth, mask = zernike_map(), disk()
    result, used = unwrap(wrap(truth), mask, method=method)
    assert used == method
    if method != "none":
        assert max_error_per_region(result, truth, mask) < 1e-9


BAD_PHASE_MASK = [
    (np.zeros(5), np.ones(5, dtype=bool), "2-D"),
    (np.zeros((4, 4)), np.ones((4, 5), dtype=bool), "shape"),
    (np.zeros((4, 4)), np.zeros((4, 4), dtype=bool), "empty"),
    (np.zeros((4, 4)), np.ones((4, 4)), "boolean"),
    (np.full((4, 4), 4.0), np.ones((4, 4), dtype=bool), "wrapped"),
    (np.full((4, 4), np.nan), np.ones((4, 4), dtype=bool), "non-finite"),
]


@pytest.mark.parametrize(("phase", "mask", "message"), BAD_PHASE_MASK)
@pytest.mark.parametrize(
    "function",
    [has_phase_jumps, unwrap_quality, unwrap_least_squares, unwrap],
    ids=lambda f: f.__name__,
)
def test_bad_phase_or_mask_raises(function, phase, mask, message):
    with pytest.raises(ValueError, match=message):
        function(phase, mask)


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"weights": np.ones((3, 3))}, "weights shape"),
        ({"weights": -np.ones((4, 4))}, ">= 0"),
        ({"weights": np.zeros((4, 4))}, "all zero"),
        ({"tol": 0.0}, "tol"),
        ({"max_iter": 0}, "max_iter"),
    ],
)
def test_bad_least_squares_options_raise(kwargs, message):
    with pytest.raises(ValueError, match=message):
        unwrap_least_squares(np.zeros((4, 4)), np.ones((4, 4), dtype=bool), **kwargs)


def test_unknown_method_raises():
    with pytest.raises(ValueError, match="unknown method 'fft'"):
        unwrap(np.zeros((4, 4)), np.ones((4, 4), dtype=bool), method="fft")


def test_cg_running_out_of_iterations_warns():
    mask = annulus_with_spiders()
    with pytest.warns(RuntimeWarning, match="did not reach"):
        unwrap_least_squares(wrap(zernike_map()), mask, tol=1e-14, max_iter=1)
