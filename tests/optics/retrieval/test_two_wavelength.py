"""Two-wavelength segment pistons against the pistons the frames were simulated with.

Set-up (the physical way): one detector of pitch ``p`` behind a focal length ``F``, frames
of 256 x 256 pixels at 1.0 and 1.1 um (synthetic wavelength 11 um).  The OTF pixel
``lambda F / (n p)`` is 1.0 cm at 1.0 um and 1.1 cm at 1.1 um, so each wavelength is simulated
on its own pupil grid and retrieved onto its own map.  R = 29 cm (a 58-pixel pupil at 1.0 um),
r = 2.5 cm, B = 92 cm > 3R + r = 89.5 cm; segment gaps of 1.5 cm.  Pistons are uniform in
+-2 lambda_1 with random tip/tilt of up to lambda_1 / 10 across a segment.
"""

import functools

import numpy as np
import pytest

from tiwfs.optics.propagation.imaging import psf
from tiwfs.optics.propagation.two_arm import two_arm_pupil
from tiwfs.optics.pupil.apertures import CircularPupil, HexSegmentedPupil
from tiwfs.optics.pupil.sampling import Geometry, Sampling
from tiwfs.optics.retrieval.retriever import Retrieval, Retriever
from tiwfs.optics.retrieval.two_wavelength import (
    segment_labels,
    segment_phases,
    synthetic_wavelength,
    two_wavelength_estimate,
)

N = 256
FOCAL = 10.0
LAM1, LAM2 = 1.0e-6, 1.1e-6
SYNTHETIC = LAM1 * LAM2 / (LAM2 - LAM1)  # 11 um
PITCH = LAM1 * FOCAL / (N * 0.01)  # detector pitch giving a 1 cm OTF pixel at LAM1
R, r, B = 0.29, 0.025, 0.92
GEOM = Geometry(R, r, B)
GAP = 0.015
ERODE = r + 0.005  # the lobe mixes neighbours within r of an edge; half a pixel more
TOL = LAM1 / 50
PUPILS = {
    7: HexSegmentedPupil.inscribed(R, 1, gap=GAP),
    18: HexSegmentedPupil.inscribed(R, 2, gap=GAP, include_centre=False),
}


def sampling(wavelength):
    return Sampling(N, wavelength, FOCAL, PITCH)


def retrieve(pupil, wavelength, piston, tip=None, tilt=None, unwrap="auto"):
    """Simulate a frame at ``wavelength`` on that wavelength's own pupil grid, retrieve it."""
    frame_sampling = sampling(wavelength)

    def opd(x, y):
        return pupil.segment_opd(x, y, piston, tip, tilt)

    arms = two_arm_pupil(N, frame_sampling.pupil_pixel, GEOM, main_opd=opd, main_aperture=pupil)
    retriever = Retriever(GEOM, frame_sampling, support=pupil, unwrap=unwrap)
    return retriever.retrieve(psf(arms, frame_sampling))


def random_motions(pupil, seed):
    rng = np.random.default_rng(seed)
    count = len(pupil.centres)
    piston = rng.uniform(-2, 2, count) * LAM1
    slope = 0.1 * LAM1 / pupil.flat_to_flat
    return piston, rng.uniform(-1, 1, count) * slope, rng.uniform(-1, 1, count) * slope


@functools.cache
def frames(segments, seed):
    pupil = PUPILS[segments]
    piston, tip, tilt = random_motions(pupil, seed)
    pair = tuple(retrieve(pupil, lam, piston, tip, tilt) for lam in (LAM1, LAM2))
    return pupil, piston, pair


def modulo(values, period):
    """``values`` wrapped into ``[-period / 2, period / 2)``."""
    return (values + period / 2) % period - period / 2


def fake_retrieval(pupil, wavelength, pixel, opd, noise=0.0, seed=0):
    """A Retrieval holding ``opd`` (plus Gaussian noise) exactly: no optics involved."""
    coords = (np.arange(64) - 32) * pixel
    x, y = coords[None, :], coords[:, None]
    mask = pupil.inside(x, y)
    wfe = opd(x, y) + noise * np.random.default_rng(seed).standard_normal(mask.shape)
    wfe = np.where(mask, wfe - wfe[mask].mean(), np.nan)
    lobe = np.where(mask, np.exp(2j * np.pi * np.nan_to_num(wfe) / wavelength), 0)
    return Retrieval(wfe, mask, lobe, coords, coords.copy(), wavelength, "fake", "none")


# --------------------------------------------------------------------------- segment phases


def test_each_wavelength_has_its_own_map_grid():
    _, _, (first, second) = frames(7, 0)
    assert second.pixel / first.pixel == pytest.approx(LAM2 / LAM1, rel=1e-12)
    assert first.wfe.shape != second.wfe.shape


def test_segment_phases_are_the_pistons_modulo_a_wave_even_across_the_cut():
    pupil = PUPILS[7]
    # Pistons of +-lambda/2 put the pixel phases on both sides of the +-pi cut.
    piston = LAM1 * np.array([0.0, 0.5, -0.499, 0.25, -0.25, 1.7, -3.2])

    def opd(x, y):
        return pupil.segment_opd(x, y, piston)

    # Noise of lambda / 200 per pixel; the median of ~100 pixels errs by ~0.004 rad.
    retrieval = fake_retrieval(pupil, LAM1, 0.01, opd, noise=LAM1 / 200)
    phases = segment_phases(retrieval, pupil, erode=ERODE)
    relative = phases - phases[0]
    expected = 2 * np.pi * piston / LAM1
    np.testing.assert_allclose(modulo(relative - expected, 2 * np.pi), 0, atol=0.02)
    assert np.all(np.abs(phases) <= np.pi)


def test_labels_are_eroded_interiors_of_the_segments():
    pupil = PUPILS[18]
    _, _, (retrieval, _) = frames(18, 0)
    kept = segment_labels(retrieval, pupil, erode=ERODE)
    x, y = np.broadcast_arrays(retrieval.x[None, :], retrieval.y[:, None])
    whole = pupil.labels(x, y)
    assert np.all((kept == whole) | (kept == -1))
    inside = kept >= 0
    dx = (x - pupil.centres[kept, 0])[inside]
    dy = (y - pupil.centres[kept, 1])[inside]
    # Every kept pixel lies at least ERODE inside each of its hexagon's three pairs of flats.
    for normal in np.deg2rad([30.0, 90.0, 150.0]):
        reach = np.abs(dx * np.cos(normal) + dy * np.sin(normal))
        assert reach.max() <= pupil.flat_to_flat / 2 - ERODE
    assert np.bincount(kept[kept >= 0]).min() >= 5


# --------------------------------------------------------------------------- pistons


@pytest.mark.parametrize("seed", [0, 1, 2])
@pytest.mark.parametrize(("segments", "reference"), [(7, 0), (18, 0)])
def test_two_wavelengths_recover_pistons_of_several_waves(segments, reference, seed):
    # 18 segments: no central one, so segment 0 is the first ring's first segment.
    pupil, piston, (first, second) = frames(segments, seed)
    truth = piston - piston[reference]
    result = two_wavelength_estimate(first, second, pupil, reference, ERODE, max_piston=4 * LAM1)
    assert result.synthetic_wavelength == pytest.approx(SYNTHETIC, rel=1e-12)
    assert np.abs(result.pistons - truth).max() < TOL
    assert result.pistons[reference] == 0
    assert result.trusted.all()
    np.testing.assert_array_equal(result.pistons, result.single + result.order * LAM1)
    assert np.abs(result.synthetic - truth).max() < 0.25 * LAM1


@pytest.mark.parametrize("unwrap", ["quality", "least-squares"])
@pytest.mark.parametrize("segments", [7, 18])
def test_single_wavelength_retrieval_is_wrong_by_whole_waves(segments, unwrap):
    pupil = PUPILS[segments]
    piston, tip, tilt = random_motions(pupil, 0)
    first = retrieve(pupil, LAM1, piston, tip, tilt, unwrap=unwrap)
    truth = piston - piston[0]
    labels = segment_labels(first, pupil, ERODE)
    levels = np.array([np.median(first.wfe[labels == k]) for k in range(len(pupil.centres))])
    single = levels - levels[0]
    error = single - truth
    # Right modulo one wave, wrong by whole waves: unwrapping cannot link separate segments.
    np.testing.assert_allclose(modulo(error, LAM1), 0, atol=TOL)
    assert np.abs(error).max() > 0.5 * LAM1
    assert np.count_nonzero(np.abs(error) > 0.5 * LAM1) >= len(pupil.centres) // 2


def test_wavelength_order_does_not_matter():
    pupil, piston, (first, second) = frames(7, 1)
    swapped = two_wavelength_estimate(second, first, pupil, erode=ERODE)
    assert swapped.wavelength == LAM2
    np.testing.assert_allclose(swapped.pistons, piston - piston[0], atol=TOL)


def test_pistons_beyond_half_the_synthetic_wavelength_alias():
    pupil = PUPILS[7]
    # Segment 1 at 0.6 Lambda aliases to -0.4 Lambda: both wrapped phases repeat after
    # Lambda = 11 lambda_1 = 10 lambda_2, so no data can tell.  Segment 2 sits just inside
    # the range, close enough to the edge to be flagged.  The others are well inside.
    piston = np.array([0.0, 0.6 * SYNTHETIC, 0.5 * SYNTHETIC - 0.1 * LAM1, 1.3e-6, -3e-6, 0, 2e-6])
    first, second = (retrieve(pupil, lam, piston, unwrap="none") for lam in (LAM1, LAM2))
    result = two_wavelength_estimate(first, second, pupil, erode=ERODE)
    expected = piston.copy()
    expected[1] -= SYNTHETIC
    np.testing.assert_allclose(result.pistons, expected, atol=TOL)
    np.testing.assert_array_equal(result.trusted, [True, True, False, True, True, True, True])


@pytest.mark.parametrize(
    ("shift", "order_error", "trusted"), [(0.1, 0, True), (0.4, 0, False), (0.6, 1, False)]
)
def test_synthetic_error_near_half_a_wave_is_flagged(shift, order_error, trusted):
    # Perturb segment 3 of the lambda_2 map so that p_synth errs by ``shift`` lambda_1:
    # an error beyond lambda_1 / 2 picks the wrong fringe order, which only the flag shows.
    pupil = PUPILS[7]
    piston = LAM1 * np.array([0.0, 1.3, -1.8, 0.7, 2.2, -0.4, -1.1])
    extra = np.zeros(7)
    extra[3] = -shift * LAM1 * LAM2 / SYNTHETIC

    def opd(extra_piston):
        return lambda x, y: pupil.segment_opd(x, y, piston + extra_piston)

    first = fake_retrieval(pupil, LAM1, 0.01, opd(0))
    second = fake_retrieval(pupil, LAM2, 0.011, opd(extra))
    result = two_wavelength_estimate(first, second, pupil, erode=ERODE)
    error = (result.pistons - piston) / LAM1
    np.testing.assert_allclose(np.delete(error, 3), 0, atol=1e-6)
    assert error[3] == pytest.approx(order_error, abs=1e-6)
    assert result.residual[3] == pytest.approx(modulo(shift, 1.0), abs=1e-6)
    assert result.trusted[3] == trusted
    assert np.delete(result.trusted, 3).all()


def test_circular_support_maps_are_accepted():
    # A map retrieved with a circular support covers the segments too (gaps hold junk).
    pupil = PUPILS[7]
    piston, tip, tilt = random_motions(pupil, 3)
    pair = []
    for lam in (LAM1, LAM2):
        frame_sampling = sampling(lam)
        arms = two_arm_pupil(
            N,
            frame_sampling.pupil_pixel,
            GEOM,
            main_opd=lambda x, y: pupil.segment_opd(x, y, piston, tip, tilt),
            main_aperture=pupil,
        )
        retriever = Retriever(GEOM, frame_sampling, support=CircularPupil(R), unwrap="none")
        pair.append(retriever.retrieve(psf(arms, frame_sampling)))
    pistons = two_wavelength_estimate(*pair, pupil, erode=ERODE).pistons
    np.testing.assert_allclose(pistons, piston - piston[0], atol=TOL)


# --------------------------------------------------------------------------- bad input


def test_synthetic_wavelength():
    assert synthetic_wavelength(LAM1, LAM2) == pytest.approx(11e-6, rel=1e-12)
    assert synthetic_wavelength(LAM2, LAM1) == synthetic_wavelength(LAM1, LAM2)
    with pytest.raises(ValueError, match="wavelengths must differ"):
        synthetic_wavelength(LAM1, LAM1)
    with pytest.raises(ValueError, match="wavelength_2"):
        synthetic_wavelength(LAM1, -LAM2)


def test_equal_wavelengths_are_rejected():
    pupil, _, (first, _) = frames(7, 0)
    with pytest.raises(ValueError, match="wavelengths must differ"):
        two_wavelength_estimate(first, first, pupil, erode=ERODE)


@pytest.mark.parametrize("max_piston", [SYNTHETIC / 2, 6e-6, np.inf, np.nan])
def test_range_beyond_the_synthetic_wavelength_is_rejected(max_piston):
    pupil, _, (first, second) = frames(7, 0)
    with pytest.raises(ValueError, match=r"max_piston .* Lambda / 2 = 5\.5e-06 m"):
        two_wavelength_estimate(first, second, pupil, erode=ERODE, max_piston=max_piston)


@pytest.mark.parametrize(
    ("options", "match"),
    [
        ({"reference_segment": 7}, r"reference_segment .* \[0, 7\), got 7"),
        ({"reference_segment": -1}, "reference_segment"),
        ({"reference_segment": 1.0}, "reference_segment"),
        ({"erode": -0.01}, "erode must lie"),
        ({"erode": PUPILS[7].flat_to_flat / 2}, "erode must lie"),
        ({"erode": 0.0899}, r"segment\(s\) .* keep no pixel"),
        ({"margin": 0.5}, "margin"),
        ({"margin": -0.1}, "margin"),
    ],
)
def test_bad_options_are_rejected(options, match):
    pupil, _, (first, second) = frames(7, 0)
    with pytest.raises(ValueError, match=match):
        two_wavelength_estimate(first, second, pupil, **{"erode": ERODE, **options})


@pytest.mark.parametrize(
    "other",
    [
        PUPILS[18],
        HexSegmentedPupil.inscribed(R, 1, gap=GAP / 3),
        HexSegmentedPupil.inscribed(R, 1, gap=GAP, center=(0.02, 0.0)),
    ],
)
def test_pupil_that_does_not_match_the_maps_is_rejected(other):
    _, _, (first, second) = frames(7, 0)
    with pytest.raises(ValueError, match="outside the retrieval mask"):
        two_wavelength_estimate(first, second, other, erode=ERODE)
