"""Tests of the Table 1 metrics against analytic truth."""

import math

import numpy as np
import pytest

from tiwfs.optics.evaluation.metrics import (
    Comparison,
    compare,
    ptv,
    remove_piston,
    remove_tilt,
    rms,
)


def disk(n=1025):
    """Unit-disk coordinates on an ``n x n`` grid centred on a pixel, and the disk mask."""
    y, x = (np.indices((n, n)) - n // 2) / (n // 2)
    return x, y, x**2 + y**2 <= 1


def test_unit_rms_defocus():
    x, y, mask = disk()
    z4 = math.sqrt(3) * (2 * (x**2 + y**2) - 1)
    # Sampling a disk of radius 512 pixels: the moments converge to ~1e-3 relative.
    assert rms(z4, mask) == pytest.approx(1.0, rel=2e-3)
    assert ptv(z4, mask) == pytest.approx(2 * math.sqrt(3), rel=1e-5)


def test_two_level_map():
    wfe = np.full((10, 10), 3e-8)
    wfe[:3] = -2e-8  # 30 % of the pixels
    mask = np.ones((10, 10), bool)
    assert ptv(wfe, mask) == pytest.approx(5e-8, rel=1e-12)
    assert rms(wfe, mask) == pytest.approx(5e-8 * math.sqrt(0.3 * 0.7), rel=1e-12)


def test_only_masked_pixels_count():
    wfe = np.full((6, 6), np.nan)
    mask = np.zeros((6, 6), bool)
    mask[1:3, 1:3] = True
    wfe[mask] = [1.0, 2.0, 3.0, 4.0]
    assert ptv(wfe, mask) == 3.0
    assert rms(wfe, mask) == pytest.approx(math.sqrt(1.25))
    residual = remove_piston(wfe, mask)
    np.testing.assert_allclose(residual[mask], [-1.5, -0.5, 0.5, 1.5])
    assert np.isnan(residual[~mask]).all()


def test_piston_invariance():
    x, y, mask = disk(65)
    rng = np.random.default_rng(3)
    wfe = 1e-7 * (x**3 - y + 0.2 * rng.standard_normal(x.shape))
    shifted = wfe + 4e-7
    assert rms(shifted, mask) == pytest.approx(rms(wfe, mask), rel=1e-9)
    assert ptv(shifted, mask) == pytest.approx(ptv(wfe, mask), rel=1e-9)
    np.testing.assert_allclose(
        remove_piston(shifted, mask)[mask], remove_piston(wfe, mask)[mask], atol=1e-20
    )
    assert np.nanmean(remove_piston(shifted, mask)) == pytest.approx(0, abs=1e-21)


def test_tilt_removal_kills_a_plane():
    x, y, mask = disk(65)
    plane = 3e-7 * x - 1.2e-7 * y + 5e-8
    residual = remove_tilt(plane, mask)
    assert np.nanmax(np.abs(residual)) < 1e-20
    assert np.isnan(residual[~mask]).all()


def test_tilt_removal_keeps_what_is_orthogonal_to_tilt():
    # On a centred disk x and y are orthogonal to constants and to rho^2, so removing the
    # tilt of defocus + plane leaves exactly the piston-free defocus.
    x, y, mask = disk(65)
    defocus = 1e-7 * (2 * (x**2 + y**2) - 1)
    residual = remove_tilt(defocus + 2e-7 * x + 1e-7 * y, mask)
    np.testing.assert_allclose(residual[mask], remove_piston(defocus, mask)[mask], atol=1e-21)


def test_tilt_removal_with_metric_coordinates():
    x, y, mask = disk(33)
    coordinates = np.linspace(-0.05, 0.05, 33)
    plane = 1e-6 * x
    residual = remove_tilt(plane, mask, x=coordinates, y=coordinates)
    assert np.nanmax(np.abs(residual)) < 1e-20
    with pytest.raises(ValueError, match="x has 5 values"):
        remove_tilt(plane, mask, x=np.zeros(5))


def test_compare_removes_piston_and_optionally_tilt():
    x, y, mask = disk(129)
    reference = 1e-7 * (2 * (x**2 + y**2) - 1)
    retrieved = reference + 3e-8 + 2e-8 * x
    plain = compare(reference, retrieved, mask)
    assert plain.reference_rms == pytest.approx(rms(reference, mask))
    assert plain.difference_ptv == pytest.approx(4e-8, rel=1e-12)
    assert plain.difference_rms == pytest.approx(rms(2e-8 * x, mask), rel=1e-12)

    tilted = compare(reference, retrieved, mask, remove_tilt=True)
    assert tilted.difference_ptv < 1e-20
    assert tilted.difference_rms < 1e-20
    assert tilted.retrieved_rms == pytest.approx(tilted.reference_rms, rel=1e-12)


def test_table1_case1_ratios():
    # Henault 2005, Table 1, case 1: difference 0.090 / 0.018 waves PTV / RMS over a
    # reference of 0.983 / 0.283 waves.  The retrieved column does not enter the ratios; it is
    # set to the reference here, not to the paper's values.
    wavelength = 0.6e-6
    waves = (0.983, 0.283, 0.983, 0.283, 0.090, 0.018)
    comparison = Comparison(*(w * wavelength for w in waves))
    assert comparison.ratio_ptv == pytest.approx(100 * 0.090 / 0.983, rel=1e-12)
    assert comparison.ratio_rms == pytest.approx(100 * 0.018 / 0.283, rel=1e-12)
    # The published 9.1 % and 6.4 % lie within the rounding of the three-decimal inputs.
    assert comparison.ratio_ptv == pytest.approx(9.1, abs=0.1)
    assert comparison.ratio_rms == pytest.approx(6.4, abs=0.05)

    table = comparison.in_waves(wavelength)
    assert list(table) == [
        "reference_ptv",
        "reference_rms",
        "retrieved_ptv",
        "retrieved_rms",
        "difference_ptv",
        "difference_rms",
        "ratio_ptv_percent",
        "ratio_rms_percent",
    ]
    assert [table[k] for k in list(table)[:6]] == pytest.approx(waves, rel=1e-12)
    assert table["ratio_ptv_percent"] == comparison.ratio_ptv
    with pytest.raises(ValueError, match="wavelength"):
        comparison.in_waves(0.0)


def test_flat_reference_gives_nan_ratio():
    assert math.isnan(Comparison(0.0, 0.0, 1e-9, 1e-9, 1e-9, 1e-9).ratio_rms)


@pytest.mark.parametrize(
    ("make_args", "message"),
    [
        (lambda w, m: (w, np.zeros_like(m)), "mask is empty"),
        (lambda w, m: (w[:-1], m), "shape"),
        (lambda w, m: (np.where(m, np.nan, w), m), "non-finite"),
        (lambda w, m: (w, m.astype(int)), "boolean"),
    ],
)
def test_invalid_inputs(make_args, message):
    wfe = np.zeros((8, 8))
    mask = np.ones((8, 8), bool)
    args = make_args(wfe, mask)
    for function in (ptv, rms, remove_piston, remove_tilt):
        with pytest.raises(ValueError, match=message):
            function(*args)


def test_compare_names_the_bad_map():
    mask = np.ones((4, 4), bool)
    good = np.zeros((4, 4))
    bad = good.copy()
    bad[1, 2] = np.inf
    with pytest.raises(ValueError, match=r"retrieved has 1 non-finite.*\[y=1, x=2\]"):
        compare(good, bad, mask)
    with pytest.raises(ValueError, match="reference shape"):
        compare(good[:2], good, mask)
