"""Focal sampling and two-aperture geometry (Henault 2005, eqs. 11 and 14).

Conventions pinned here: SI units (metres); the OTF of an ``n x n`` frame of pitch ``p`` is
sampled in pupil coordinates with pixel ``lambda F / (n p)``; the pupil origin is index
``n // 2``; the reference pupil centre is ``B (cos th, sin th)``; the crossed lobe needs
``B > 3R + r`` (eq. 14) and must fit inside the array half-width ``(n/2 - 1)`` pixels.
"""

import math
import warnings

import numpy as np
import pytest

from tiwfs.optics.pupil.sampling import Geometry, Sampling

WAVELENGTH = 633e-9
FOCAL = 17.5
PITCH = 6.5e-6


# --------------------------------------------------------------------------- Sampling


def test_pupil_pixel_is_lambda_f_over_n_p():
    s = Sampling(512, WAVELENGTH, FOCAL, PITCH)
    # Written out by hand: 633e-9 * 17.5 / (512 * 6.5e-6) = 3.3285...e-3 m.
    assert s.pupil_pixel == pytest.approx(633e-9 * 17.5 / (512 * 6.5e-6), rel=1e-15)
    assert s.pupil_pixel == pytest.approx(3.32857572115e-3, rel=1e-10)
    # Doubling the frame halves the OTF pixel; doubling the wavelength doubles it.
    assert Sampling(1024, WAVELENGTH, FOCAL, PITCH).pupil_pixel == pytest.approx(
        s.pupil_pixel / 2, rel=1e-15
    )
    assert Sampling(512, 2 * WAVELENGTH, FOCAL, PITCH).pupil_pixel == pytest.approx(
        2 * s.pupil_pixel, rel=1e-15
    )


@pytest.mark.parametrize("n", [2, 256, 1024])
@pytest.mark.parametrize("pupil_pixel", [1e-3, 0.0123, 0.5])
def test_from_pupil_pixel_round_trip(n, pupil_pixel):
    s = Sampling.from_pupil_pixel(n, WAVELENGTH, FOCAL, pupil_pixel)
    assert s.n == n
    assert s.wavelength == WAVELENGTH and s.focal_length == FOCAL
    assert s.pixel_pitch == pytest.approx(WAVELENGTH * FOCAL / (n * pupil_pixel), rel=1e-15)
    assert s.pupil_pixel == pytest.approx(pupil_pixel, rel=1e-14)
    again = Sampling.from_pupil_pixel(n, WAVELENGTH, FOCAL, s.pupil_pixel)
    assert again.pixel_pitch == pytest.approx(s.pixel_pitch, rel=1e-14)


def test_pupil_coordinates_origin_on_n_over_2():
    s = Sampling.from_pupil_pixel(8, WAVELENGTH, FOCAL, 0.25)
    np.testing.assert_allclose(s.pupil_coordinates(), 0.25 * np.arange(-4, 4), atol=1e-15)
    assert s.pupil_coordinates()[8 // 2] == 0.0


@pytest.mark.parametrize("n", [3, 511, 1, 0, -2, -512])
def test_odd_or_tiny_n_raises_naming_it(n):
    with pytest.raises(ValueError, match=rf"n must be .*got {n}\b"):
        Sampling(n, WAVELENGTH, FOCAL, PITCH)


@pytest.mark.parametrize("n", [512.0, "512", None])
def test_non_integer_n_raises(n):
    with pytest.raises(ValueError, match="n must be"):
        Sampling(n, WAVELENGTH, FOCAL, PITCH)


def test_numpy_integer_n_is_accepted():
    assert Sampling(np.int64(256), WAVELENGTH, FOCAL, PITCH).n == 256


BAD_VALUES = [0.0, -1e-6, math.nan, math.inf, -math.inf]


@pytest.mark.parametrize("bad", BAD_VALUES)
@pytest.mark.parametrize("name", ["wavelength", "focal_length", "pixel_pitch"])
def test_non_positive_or_non_finite_sampling_values_raise(name, bad):
    values = {"wavelength": WAVELENGTH, "focal_length": FOCAL, "pixel_pitch": PITCH}
    values[name] = bad
    with pytest.raises(ValueError, match=rf"{name} must be a finite positive number, got"):
        Sampling(512, **values)


@pytest.mark.parametrize("bad", BAD_VALUES)
@pytest.mark.parametrize("name", ["wavelength", "focal_length", "pupil_pixel"])
def test_from_pupil_pixel_rejects_bad_values(name, bad):
    values = {"wavelength": WAVELENGTH, "focal_length": FOCAL, "pupil_pixel": 0.01}
    values[name] = bad
    with pytest.raises(ValueError, match=rf"{name} must be a finite positive number"):
        Sampling.from_pupil_pixel(512, **values)


def test_error_message_quotes_the_value():
    with pytest.raises(ValueError, match=r"got -2\.5e-07"):
        Sampling(512, -2.5e-7, FOCAL, PITCH)


# --------------------------------------------------------------------------- Geometry


def test_geometry_baseline_vector_and_derived_sizes():
    g = Geometry(1.0, 0.1, 4.0, math.radians(30))
    bx, by = g.baseline_vector
    assert bx == pytest.approx(4.0 * math.sqrt(3) / 2, rel=1e-15)
    assert by == pytest.approx(2.0, rel=1e-15)
    assert g.lobe_radius == pytest.approx(1.1)
    assert g.minimum_baseline == pytest.approx(3.1)
    assert Geometry(1.0, 0.1, 4.0).baseline_vector == (4.0, 0.0)


@pytest.mark.parametrize("r", [1.0, 1.5])
def test_reference_not_smaller_than_pupil_raises(r):
    with pytest.raises(ValueError, match=r"reference_radius r = .* must be smaller than"):
        Geometry(1.0, r, 10.0)


@pytest.mark.parametrize("bad", BAD_VALUES)
@pytest.mark.parametrize("name", ["pupil_radius", "reference_radius", "baseline"])
def test_non_positive_geometry_sizes_raise(name, bad):
    values = {"pupil_radius": 1.0, "reference_radius": 0.1, "baseline": 4.0}
    values[name] = bad
    with pytest.raises(ValueError, match=rf"{name} must be a finite positive number"):
        Geometry(**values)


@pytest.mark.parametrize("bad", [math.nan, math.inf])
def test_non_finite_baseline_angle_raises(bad):
    with pytest.raises(ValueError, match="baseline_angle must be finite"):
        Geometry(1.0, 0.1, 4.0, bad)


# R = 1, r = 0.1 -> 3R + r = 3.1; with a 0.01 m pixel and n = 1024 the half-width is 5.11 m.
PIXEL, N = 0.01, 1024


@pytest.mark.parametrize("baseline", [2.0, 3.0, 3.1])
def test_overlapping_lobes_raise(baseline):
    # Eq. 14 is strict: B = 3R + r exactly already touches the central OTF term.
    g = Geometry(1.0, 0.1, baseline)
    with pytest.raises(ValueError, match=r"3R \+ r.*allow_overlap=True"):
        g.validate(PIXEL, N)


def test_allow_overlap_warns_instead():
    g = Geometry(1.0, 0.1, 3.0)
    with pytest.warns(UserWarning, match="overlaps the central term"):
        g.validate(PIXEL, N, allow_overlap=True)


def test_baseline_just_above_minimum_passes_silently():
    g = Geometry(1.0, 0.1, 3.1 * (1 + 1e-9))
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        g.validate(PIXEL, N)
        g.validate(PIXEL, N, allow_overlap=True)


def test_aliasing_raises_and_just_inside_passes():
    limit = (N / 2 - 1) * PIXEL  # 5.11 m
    Geometry(1.0, 0.1, limit - 1.1 - 1e-9).validate(PIXEL, N)
    with pytest.raises(ValueError, match=r"would alias"):
        Geometry(1.0, 0.1, limit - 1.1 + 1e-6).validate(PIXEL, N)
    # The same baseline fits once the OTF pixel is coarser (the array spans more metres).
    Geometry(1.0, 0.1, limit - 1.1 + 1e-6).validate(2 * PIXEL, N)


def test_aliasing_is_checked_per_axis_for_an_oblique_baseline():
    # At 45 deg, |B| + R + r exceeds the half-width but each projection fits: the DFT wraps
    # each axis separately, so the lobe box [-B cos - (R + r), ...] is what must fit.
    b = 5.5
    assert b + 1.1 > (N / 2 - 1) * PIXEL
    Geometry(1.0, 0.1, b, math.radians(45)).validate(PIXEL, N)
    with pytest.raises(ValueError, match="alias"):
        Geometry(1.0, 0.1, b, 0.0).validate(PIXEL, N)
    with pytest.raises(ValueError, match="alias"):
        Geometry(1.0, 0.1, b, math.radians(-90)).validate(PIXEL, N)


def test_validate_rejects_bad_pixel():
    with pytest.raises(ValueError, match="pupil_pixel must be a finite positive number"):
        Geometry(1.0, 0.1, 4.0).validate(0.0, N)
