"""Phase screens against Kolmogorov / von Karman theory, and their reproducibility."""

import numpy as np
import pytest

from tiwfs.optics.pupil.screens import phase_screen, von_karman_psd

WAVELENGTH = 500e-9
R0 = 0.1


def to_phase(opd: np.ndarray, wavelength: float = WAVELENGTH) -> np.ndarray:
    return opd * (2 * np.pi / wavelength)


def structure_function(phase: np.ndarray, shift: int) -> float:
    """Mean squared phase difference at ``shift`` pixels, along x and y, without wrap-around."""
    dx = phase[:, shift:] - phase[:, :-shift]
    dy = phase[shift:, :] - phase[:-shift, :]
    return 0.5 * (np.mean(dx**2) + np.mean(dy**2))


def test_psd_values():
    # 0.023 * 0.1^(-5/3) * 1^(-11/3) and 0.023 * 0.1^(-5/3) * (0.1^2 + 0.1^2)^(-11/6).
    np.testing.assert_allclose(von_karman_psd(1.0, 0.1), 1.0675654, rtol=1e-7)
    np.testing.assert_allclose(von_karman_psd(0.1, 0.1, outer_scale=10.0), 1390.5059, rtol=1e-7)
    # Von Karman saturates at 0.023 r0^(-5/3) L0^(11/3) and meets Kolmogorov at f >> 1/L0.
    np.testing.assert_allclose(
        von_karman_psd(0.0, 0.2, 5.0), 0.023 * 0.2 ** (-5 / 3) * 5 ** (11 / 3)
    )
    np.testing.assert_allclose(von_karman_psd(1e3, 0.2, 5.0), von_karman_psd(1e3, 0.2), rtol=1e-7)
    assert von_karman_psd(0.0, 0.1) == np.inf


def test_shape_and_zero_mean():
    screen = phase_screen(64, 0.01, R0, rng=0)
    assert screen.shape == (64, 64)
    assert np.all(np.isfinite(screen))
    assert abs(screen.mean()) < 1e-12 * screen.std()


def test_reproducible_from_seed_or_generator():
    a = phase_screen(64, 0.01, R0, rng=3)
    np.testing.assert_array_equal(a, phase_screen(64, 0.01, R0, rng=3))
    np.testing.assert_array_equal(a, phase_screen(64, 0.01, R0, rng=np.random.default_rng(3)))
    assert not np.allclose(a, phase_screen(64, 0.01, R0, rng=4))


def test_opd_is_phase_at_the_r0_wavelength():
    # The same r0 quoted at twice the wavelength is the same phase there, so twice the OPD.
    short = phase_screen(32, 0.01, R0, rng=5, r0_wavelength=500e-9)
    long = phase_screen(32, 0.01, R0, rng=5, r0_wavelength=1000e-9)
    np.testing.assert_allclose(long, 2 * short, rtol=1e-12)


def test_kolmogorov_structure_function():
    # n = 512 of 2 cm (D = 10.24 m); separations 4 to 16 cm, at most D/64.  The three
    # sub-harmonic levels leave the power below 1/(54 D) out and read ~10 % low here
    # (200-screen mean ratios 0.92, 0.91, 0.90); 20 screens keep the scatter to a few %.
    n, pixel, shifts, screens = 512, 0.02, (2, 4, 8), 20
    measured = np.zeros(len(shifts))
    for seed in range(screens):
        phase = to_phase(phase_screen(n, pixel, R0, rng=seed))
        measured += [structure_function(phase, s) for s in shifts]
    measured /= screens
    theory = 6.88 * (np.array(shifts) * pixel / R0) ** (5 / 3)
    np.testing.assert_allclose(measured / theory, 1.0, atol=0.2)


def test_subharmonics_add_low_order_power():
    phase = to_phase(phase_screen(128, 0.02, R0, rng=1))
    bare = to_phase(phase_screen(128, 0.02, R0, rng=1, subharmonics=False))
    assert structure_function(phase, 32) > structure_function(bare, 32)


def test_von_karman_variance():
    # Outer scale L0 = 0.5 m << D = 5.12 m: the screen holds nearly all of the phase variance
    # 2 pi * 0.023 * (3/5) (L0/r0)^(5/3), short by ~1.5 % of power above the Nyquist frequency.
    outer_scale = 0.5
    theory = 2 * np.pi * 0.023 * 0.6 * (outer_scale / R0) ** (5 / 3)
    variance = np.mean(
        [np.var(to_phase(phase_screen(256, 0.02, R0, outer_scale, rng=s))) for s in range(8)]
    )
    np.testing.assert_allclose(variance / theory, 1.0, atol=0.06)


def test_short_outer_scale_has_less_variance_than_kolmogorov():
    # Same seed, same noise: every Fourier amplitude shrinks when L0 becomes finite.
    kolmogorov = phase_screen(128, 0.02, R0, rng=2)
    von_karman = phase_screen(128, 0.02, R0, outer_scale=1.0, rng=2)
    assert np.var(von_karman) < 0.5 * np.var(kolmogorov)


@pytest.mark.parametrize(
    ("kwargs", "name"),
    [
        ({"r0": 0.0}, "r0"),
        ({"r0": -0.1}, "r0"),
        ({"pixel": 0.0}, "pixel"),
        ({"pixel": -1e-3}, "pixel"),
        ({"n": 1}, "n"),
        ({"n": 16.0}, "n"),
        ({"outer_scale": 0.0}, "outer_scale"),
        ({"r0_wavelength": 0.0}, "r0_wavelength"),
    ],
)
def test_bad_inputs(kwargs, name):
    args = {"n": 16, "pixel": 0.01, "r0": R0} | kwargs
    with pytest.raises(ValueError, match=rf"^{name} must"):
        phase_screen(**args, rng=0)


def test_psd_rejects_bad_r0():
    with pytest.raises(ValueError, match="r0"):
        von_karman_psd(1.0, 0.0)
