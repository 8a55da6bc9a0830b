"""Photon budget (tiwfs.optics.propagation.source) against textbook numbers and its scaling laws."""

import math

import numpy as np
import pytest

from tiwfs.optics.propagation.source import (
    BANDS,
    UniformDisk,
    collecting_area,
    get_band,
    photon_energy,
    photon_rate,
    photons_per_frame,
)
from tiwfs.optics.pupil.sampling import Geometry

CM2 = 1e-4  # m^2
ANGSTROM = 1e-10  # m


def test_v0_star_gives_about_1000_photons_per_s_cm2_angstrom():
    # The textbook rule of thumb: a V = 0 star delivers ~1000 photons s^-1 cm^-2 A^-1.
    v = get_band("V")
    per_angstrom = photon_rate(0.0, "V", CM2) / (v.width / ANGSTROM)
    assert per_angstrom == pytest.approx(1000.0, rel=0.10)


def test_v0_star_matches_the_jansky_rule_of_thumb():
    # Independent route: V = 0 is ~3640 Jy and 1 Jy = 1.51e7 photons s^-1 m^-2 per unit
    # d lambda / lambda (Bessell 1979 zero point; h = 6.626e-34 J s).
    v = get_band("V")
    per_dlnlambda = photon_rate(0.0, "V", 1.0) / v.fractional_width
    assert per_dlnlambda == pytest.approx(3640 * 1.51e7, rel=0.10)


def test_photon_energy_is_hc_over_lambda():
    # A 1 eV photon has lambda = 1239.84198 nm (CODATA); hc / lambda in joules.
    assert photon_energy(1239.84198e-9) == pytest.approx(1.602176634e-19, rel=1e-6)


def test_five_magnitudes_is_a_factor_100():
    for name in BANDS:
        assert photon_rate(3.0, name, 1.0) / photon_rate(8.0, name, 1.0) == pytest.approx(
            100.0, rel=1e-12
        )
    assert photon_rate(0.0, "K", 1.0) / photon_rate(1.0, "K", 1.0) == pytest.approx(
        10**0.4, rel=1e-12
    )


def test_linear_in_area_exposure_throughput():
    base = photons_per_frame(5.0, "R", 2.0, 0.01, 0.5)
    assert photons_per_frame(5.0, "R", 6.0, 0.01, 0.5) == pytest.approx(3 * base, rel=1e-12)
    assert photons_per_frame(5.0, "R", 2.0, 0.07, 0.5) == pytest.approx(7 * base, rel=1e-12)
    assert photons_per_frame(5.0, "R", 2.0, 0.01, 0.25) == pytest.approx(base / 2, rel=1e-12)
    assert base == pytest.approx(photon_rate(5.0, "R", 2.0, 0.5) * 0.01, rel=1e-12)


def test_narrow_filter_scales_linearly_with_its_width():
    v = get_band("V")
    full = photon_rate(0.0, "V", 1.0)
    assert photon_rate(0.0, "V", 1.0, bandwidth_fraction=v.fractional_width) == pytest.approx(
        full, rel=1e-12
    )
    assert photon_rate(0.0, "V", 1.0, bandwidth_fraction=0.02) == pytest.approx(
        full * 0.02 / v.fractional_width, rel=1e-12
    )
    assert photons_per_frame(0.0, "V", 1.0, 2.0, bandwidth_fraction=0.01) == pytest.approx(
        2 * full * 0.01 / v.fractional_width, rel=1e-12
    )


def test_band_table_is_ordered_and_case_insensitive():
    wavelengths = [b.wavelength for b in BANDS.values()]
    assert list(BANDS) == ["U", "B", "V", "R", "I", "J", "H", "K"]
    assert wavelengths == sorted(wavelengths)
    assert 0.3e-6 < wavelengths[0] and wavelengths[-1] < 2.5e-6
    assert get_band("k") is BANDS["K"]
    assert get_band(BANDS["J"]) is BANDS["J"]
    # Redder bands carry fewer zero-magnitude photons per unit wavelength (Vega is hot).
    per_m = [photon_rate(0.0, b, 1.0) / b.width for b in BANDS.values()]
    assert per_m[2:] == sorted(per_m[2:], reverse=True)


@pytest.mark.parametrize(
    ("kwargs", "word"),
    [
        ({"band": "Z"}, "band"),
        ({"magnitude": math.nan}, "magnitude"),
        ({"collecting_area": 0.0}, "collecting_area"),
        ({"collecting_area": -1.0}, "collecting_area"),
        ({"throughput": 0.0}, "throughput"),
        ({"throughput": 1.2}, "throughput"),
        ({"exposure": 0.0}, "exposure"),
        ({"exposure": math.inf}, "exposure"),
        ({"bandwidth_fraction": 0.0}, "bandwidth_fraction"),
        ({"bandwidth_fraction": 0.5}, "bandwidth_fraction"),
    ],
)
def test_bad_inputs_raise_naming_the_parameter(kwargs, word):
    args = {"magnitude": 5.0, "band": "V", "collecting_area": 1.0, "exposure": 1.0}
    args.update(kwargs)
    with pytest.raises(ValueError, match=word):
        photons_per_frame(**args)


# --- the two-arm collecting area and the source's extent ---------------------------------


def test_both_arms_collect_the_reference_scaled_by_c_a_squared():
    geometry = Geometry(0.25, 0.025, 1.0)
    assert collecting_area(geometry) == pytest.approx(math.pi * (0.25**2 + 0.025**2), rel=1e-15)
    assert collecting_area(geometry, 0.5) == pytest.approx(
        math.pi * (0.25**2 + 0.25 * 0.025**2), rel=1e-15
    )
    with pytest.raises(ValueError, match="amplitude_ratio"):
        collecting_area(geometry, 0.0)


def test_a_point_source_is_one_direction_on_the_axis():
    points, weights = UniformDisk().points()
    np.testing.assert_array_equal(points, [[0.0, 0.0]])
    np.testing.assert_array_equal(weights, [1.0])


@pytest.mark.parametrize("rings", [1, 3, 6])
def test_disk_points_sample_equal_areas_of_the_disk(rings):
    theta = 2e-7
    points, weights = UniformDisk(theta, rings).points()
    assert len(points) == 1 + 3 * rings * (rings + 1)  # 1 + 6 + 12 + ... points
    assert weights.sum() == pytest.approx(1.0, rel=1e-15)
    np.testing.assert_allclose(weights, weights[0])  # equal areas, equal weights
    radius = np.hypot(points[:, 0], points[:, 1])
    assert radius.max() < theta / 2
    np.testing.assert_allclose(points.mean(axis=0), 0.0, atol=1e-12 * theta)
    # A uniform disk's second moment <rho^2> = (theta/2)^2 / 2, to the sampling's accuracy.
    second_moment = np.sum(weights * radius**2) / ((theta / 2) ** 2 / 2)
    assert second_moment == pytest.approx(1.0, rel=0.25 / rings)


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"diameter": -1e-7}, "diameter must be finite and >= 0 rad, got -1e-07"),
        ({"diameter": float("inf")}, "diameter must be finite"),
        ({"rings": -1}, "rings must be an integer >= 0, got -1"),
        ({"rings": 2.0}, "rings must be an integer"),
    ],
)
def test_bad_disk_sources_are_refused(kwargs, match):
    with pytest.raises(ValueError, match=match):
        UniformDisk(**kwargs)
