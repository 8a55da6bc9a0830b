"""Zernike polynomials against Noll (1976) and the closed forms, and fits on awkward pupils."""

from math import factorial

import numpy as np
import pytest

from tiwfs.optics.pupil.zernike import (
    fit,
    noll_to_nm,
    synthesize,
    zernike,
    zernike_basis,
    zernike_polar,
)

# Noll (1976), Table I: Z1 ... Z11.
NOLL_TABLE = [
    (0, 0),
    (1, 1),
    (1, -1),
    (2, 0),
    (2, -2),
    (2, 2),
    (3, -1),
    (3, 1),
    (3, -3),
    (3, 3),
    (4, 0),
]

S3, S5, S6, S7, S8 = np.sqrt([3, 5, 6, 7, 8])
CLOSED_FORMS = {
    1: lambda r, t: np.ones_like(r),
    2: lambda r, t: 2 * r * np.cos(t),
    3: lambda r, t: 2 * r * np.sin(t),
    4: lambda r, t: S3 * (2 * r**2 - 1),
    5: lambda r, t: S6 * r**2 * np.sin(2 * t),
    6: lambda r, t: S6 * r**2 * np.cos(2 * t),
    7: lambda r, t: S8 * (3 * r**3 - 2 * r) * np.sin(t),
    8: lambda r, t: S8 * (3 * r**3 - 2 * r) * np.cos(t),
    9: lambda r, t: S8 * r**3 * np.sin(3 * t),
    10: lambda r, t: S8 * r**3 * np.cos(3 * t),
    11: lambda r, t: S5 * (6 * r**4 - 6 * r**2 + 1),
    22: lambda r, t: S7 * (20 * r**6 - 30 * r**4 + 12 * r**2 - 1),
}


def explicit_radial(n: int, m: int, rho: np.ndarray) -> np.ndarray:
    """R_n^|m| from its factorial sum (Noll 1976, eq. 2), independent of the Jacobi route."""
    m = abs(m)
    return sum(
        (-1) ** k
        * factorial(n - k)
        / (factorial(k) * factorial((n + m) // 2 - k) * factorial((n - m) // 2 - k))
        * rho ** (n - 2 * k)
        for k in range((n - m) // 2 + 1)
    )


def grid(n: int, radius: float) -> tuple[np.ndarray, np.ndarray]:
    """Row x and column y in metres, the origin on index n // 2, the disk edge on the array edge."""
    c = (np.arange(n) - n // 2) * (radius / (n // 2))
    return c[None, :], c[:, None]


def test_noll_table():
    assert [noll_to_nm(j) for j in range(1, 12)] == NOLL_TABLE


def test_noll_orders_are_complete():
    # Each radial order n holds m = -n, -n+2, ..., n exactly once, in Noll's j range for n.
    for n in range(12):
        js = range(n * (n + 1) // 2 + 1, (n + 1) * (n + 2) // 2 + 1)
        pairs = [noll_to_nm(j) for j in js]
        assert {p[0] for p in pairs} == {n}
        assert sorted(p[1] for p in pairs) == list(range(-n, n + 1, 2))
        # Noll: even j carries the cosine (m > 0), odd j the sine (m < 0).
        assert all((m > 0) == (j % 2 == 0) for j, (_, m) in zip(js, pairs, strict=True) if m)


@pytest.mark.parametrize("j", [0, -3, 2.0, True, "4"])
def test_noll_rejects_bad_index(j):
    with pytest.raises(ValueError, match="Noll index j"):
        noll_to_nm(j)


@pytest.mark.parametrize("j", sorted(CLOSED_FORMS))
def test_closed_forms_beyond_the_unit_disk(j):
    rng = np.random.default_rng(j)
    rho = rng.uniform(0, 1.5, 200)  # no masking: rho > 1 extrapolates the polynomial
    theta = rng.uniform(-np.pi, np.pi, 200)
    np.testing.assert_allclose(zernike(j, rho, theta), CLOSED_FORMS[j](rho, theta), atol=1e-12)


@pytest.mark.parametrize("j", [37, 56, 67, 100])
def test_high_order_radial_matches_factorial_sum(j):
    n, m = noll_to_nm(j)
    rho = np.linspace(0, 1.2, 25)
    theta = 0.3
    angular = 1.0 if m == 0 else (np.cos(m * theta) if m > 0 else np.sin(-m * theta))
    norm = np.sqrt(n + 1) if m == 0 else np.sqrt(2 * (n + 1))
    expected = norm * explicit_radial(n, m, rho) * angular
    np.testing.assert_allclose(zernike(j, rho, theta), expected, rtol=1e-10, atol=1e-10)


def test_unit_rms_and_orthogonal_on_fine_disk():
    x, y = grid(1001, 1.0)
    rho, theta = zernike_polar(x, y, 1.0)
    inside = rho <= 1
    rho, theta = rho[inside], theta[inside]
    modes = np.stack([zernike(j, rho, theta) for j in range(1, 16)])
    gram = modes @ modes.T / inside.sum()
    np.testing.assert_allclose(gram, np.eye(15), atol=1e-3)


def test_polar_coordinates_about_a_centre():
    rho, theta = zernike_polar(
        np.array([3.0, 1.0, -1.0]), np.array([2.0, 4.0, 2.0]), radius=2.0, center=(1.0, 2.0)
    )
    np.testing.assert_allclose(rho, [1.0, 1.0, 1.0])
    np.testing.assert_allclose(theta, [0.0, np.pi / 2, np.pi])


def test_basis_matches_pointwise_modes_and_masks():
    x, y = grid(32, 0.5)
    mask = np.hypot(x, y) <= 0.5
    basis = zernike_basis([4, 7, 2], x, y, 0.5, mask)
    assert basis.shape == (3, 32, 32)
    rho, theta = zernike_polar(x, y, 0.5)
    for k, j in enumerate([4, 7, 2]):
        np.testing.assert_array_equal(basis[k][mask], zernike(j, rho, theta)[mask])
        assert np.all(basis[k][~mask] == 0)


def test_basis_rejects_two_1d_vectors():
    c = np.linspace(-1, 1, 8)
    with pytest.raises(ValueError, match="2-D"):
        zernike_basis([1], c, c, 1.0)


def test_synthesize_sequence_is_noll_from_one():
    x, y = grid(16, 1.0)
    from_sequence = synthesize([0.0, 1e-9, 0.0, 2e-9], x, y, 1.0)
    from_mapping = synthesize({2: 1e-9, 4: 2e-9}, x, y, 1.0)
    rho, theta = zernike_polar(x, y, 1.0)
    expected = 1e-9 * CLOSED_FORMS[2](rho, theta) + 2e-9 * CLOSED_FORMS[4](rho, theta)
    np.testing.assert_allclose(from_sequence, expected, rtol=1e-12, atol=1e-24)
    np.testing.assert_array_equal(from_sequence, from_mapping)


def annulus_with_spiders(x, y, radius):
    """Circular pupil, 30 % central obscuration, four spider vanes two pixels wide."""
    r = np.hypot(x, y)
    vane = 2 * (x[0, 1] - x[0, 0])
    spiders = (np.abs(x) < vane / 2) | (np.abs(y) < vane / 2)
    return (r <= radius) & (r >= 0.3 * radius) & ~spiders


def half_disk(x, y, radius):
    """A partial pupil: the part of the disk with y >= 0."""
    return (np.hypot(x, y) <= radius) & (y >= 0)


def sub_aperture(x, y, radius):
    """A disk of a third the radius, off the grid origin."""
    return np.hypot(x - 0.5, y + 0.3) <= radius / 3


@pytest.mark.parametrize(
    ("pupil", "center", "scale"),
    [
        (lambda x, y, r: np.hypot(x, y) <= r, (0.0, 0.0), 1.0),
        (annulus_with_spiders, (0.0, 0.0), 1.0),
        (half_disk, (0.0, 0.0), 1.0),
        # Polynomials centred on and normalised to the sub-aperture itself.
        (sub_aperture, (0.5, -0.3), 1 / 3),
    ],
    ids=["disk", "annulus with spiders", "half disk", "sub-aperture"],
)
def test_round_trip_fit(pupil, center, scale):
    radius = 1.2
    x, y = grid(128, radius)
    mask = pupil(x, y, radius)
    js = list(range(1, 22))
    truth = np.random.default_rng(7).normal(0, 1, len(js))
    wfe = synthesize(truth, x, y, scale * radius, center=center)
    # Pixels outside the mask must not matter, not even NaN ones.
    wfe[~mask] = np.nan
    fitted = fit(wfe, mask, x, y, scale * radius, js, center=center)
    np.testing.assert_allclose(fitted, truth, rtol=0, atol=1e-10)


def test_fit_subset_of_modes_in_any_order():
    x, y = grid(64, 1.0)
    mask = np.hypot(x, y) <= 1.0
    wfe = synthesize({11: 3.0, 4: -1.0, 6: 0.5}, x, y, 1.0)
    fitted = fit(wfe, mask, x, y, 1.0, [11, 6, 4])
    np.testing.assert_allclose(fitted, [3.0, 0.5, -1.0], atol=1e-12)


def test_fit_rejects_too_few_pixels():
    x, y = grid(16, 1.0)
    mask = np.zeros((16, 16), dtype=bool)
    mask[8, 5:9] = True
    with pytest.raises(ValueError, match="4 pixel.*6 modes"):
        fit(np.zeros((16, 16)), mask, x, y, 1.0, range(1, 7))


def test_fit_rejects_non_finite_inside_mask():
    x, y = grid(16, 1.0)
    mask = np.hypot(x, y) <= 1.0
    wfe = np.zeros((16, 16))
    wfe[8, 9] = np.inf
    with pytest.raises(ValueError, match=r"non-finite.*\[y=8, x=9\]"):
        fit(wfe, mask, x, y, 1.0, [1, 2, 3])


def test_fit_rejects_shape_mismatch_and_repeated_modes():
    x, y = grid(16, 1.0)
    mask = np.ones((16, 16), dtype=bool)
    with pytest.raises(ValueError, match="wfe shape"):
        fit(np.zeros((8, 8)), mask, x, y, 1.0, [1])
    with pytest.raises(ValueError, match="repeat"):
        fit(np.zeros((16, 16)), mask, x, y, 1.0, [1, 2, 1])


def test_fit_warns_when_modes_are_degenerate_on_the_mask():
    # On a single row (y = 0) tip and piston are fine, but tilt (Z3 ~ y) vanishes.
    x, y = grid(16, 1.0)
    mask = np.zeros((16, 16), dtype=bool)
    mask[8, :] = True
    with pytest.warns(RuntimeWarning, match="rank 2"):
        fit(np.zeros((16, 16)), mask, x, y, 1.0, [1, 2, 3])


def test_radius_must_be_positive():
    with pytest.raises(ValueError, match="radius"):
        zernike_polar(0.0, 0.0, 0.0)
