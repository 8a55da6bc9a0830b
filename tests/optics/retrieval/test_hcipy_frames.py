"""Cross-validation on HCIPy's frames (issue 22): plain and deconvolved errors against the
analytic WFE, on a geometry, grid, sampling and axis unrelated to ours.

The frames (``tests/hcipy_frames.py``): R = 0.3 m, r = 0.035 m, B = 1.13 m, lambda = 0.8 um,
F = 12 m, a 512-pixel detector of 3.22 um pixels (3.2 pixels per lambda F / D, a 5.8 mm
pupil pixel), the axis between pixels, HCIPy's pupil samples of 2.3 mm, Zernike Noll
4 = 0.07, 6 = -0.09, 8 = 0.06, 12 = 0.04 waves.  The acceptance bounds are the issue's:
the deconvolution at most lambda/300 over the support and 0.003 waves inside R - r (away
from the vanes), without falling back, noiseless and at 1e9 photons, and noiseless below
plain's errors both ways.  Measured values are in the comments (benchmarks/bench_hcipy_frames.py
prints them all).
"""

import warnings
from dataclasses import replace

import numpy as np
import pytest

hcipy = pytest.importorskip("hcipy")

import hcipy_frames  # noqa: E402
from hcipy_frames import HcipySetup, retriever, support  # noqa: E402

SETUP = HcipySetup(n=512, pitch=2 * HcipySetup.pitch)


def errors(setup: HcipySetup, method: str):
    """(full, inner) errors of one method on the setup's frame, and the retrieval."""
    frame = hcipy_frames.frame(setup)
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # no fallback, no header note: nothing to warn of
        result = retriever(setup, method).retrieve(frame)
    return hcipy_frames.errors(result, setup), result


@pytest.mark.parametrize("aperture", ["obscured", "hexagonal"])
def test_our_supports_are_hcipys_apertures(aperture):
    setup = replace(SETUP, aperture=aperture)
    grid = hcipy.make_pupil_grid(300, 0.7)
    drawn = np.asarray(hcipy_frames._main_aperture(setup)(grid)) > 0.5
    ours = support(setup).inside(np.asarray(grid.x), np.asarray(grid.y))
    assert np.array_equal(drawn, ours) and drawn.sum() > 30000


# Measured (plain full / inner; deconvolved full / inner, the interior by the smooth-phase
# inversion): binary 0.0119 / 0.0044, 0.0008 / 0.00011; supersampled 0.0122 / 0.0044,
# 0.0018 / 0.00005; obscured + spiders 0.0130 / 0.0046, 0.0018 / 0.00005; pixel-integrated
# 0.0122 / 0.0044, 0.0018 / 0.00005 (the solve alone: 0.0017 / 0.0017, 0.0018 / 0.0006,
# 0.0019 / 0.0008, 0.0020 / 0.0009).
NOISELESS = {
    "binary": {"supersample": 1},
    "supersampled": {},
    "obscured": {"aperture": "obscured"},
    "pixel-integrated": {"pixel_fine": 4},
}


@pytest.mark.parametrize("name", list(NOISELESS))
def test_noiseless_frames_meet_the_acceptance_and_beat_plain(name):
    setup = replace(SETUP, **NOISELESS[name])
    (full, inner), result = errors(setup, "deconvolve")
    (plain_full, plain_inner), _ = errors(setup, "plain")
    assert not result.fell_back and result.calibration is not None
    assert full <= 1 / 300 and inner <= 0.003
    assert full < plain_full and inner < plain_inner
    # The fit leaves the header's geometry, which is right, within a tenth of a pixel and
    # a percent.
    assert result.calibration.shift_pixels < 0.1
    assert abs(result.calibration.parameters.radius_percent) < 1


# Measured (seed 7): 0.0021 / 0.0003 (circular), 0.0023 / 0.0002 (obscured + spiders; the solve
# alone 0.0026 / 0.0017 and 0.0031 / 0.0028); plain 0.0122 / 0.0042 and 0.0130 / 0.0045.
@pytest.mark.parametrize("aperture", ["circular", "obscured"])
def test_frames_at_1e9_photons_meet_the_acceptance(aperture):
    setup = replace(SETUP, aperture=aperture, photons=1e9, seed=7)
    (full, inner), result = errors(setup, "deconvolve")
    assert not result.fell_back
    assert full <= 1 / 300 and inner <= 0.003


def test_hexagonal_segments_are_retrieved_better_than_plain():
    # Measured: plain 0.0083 / 0.0037, deconvolved 0.0009 / 0.00004 (inner: the segments'
    # parts farther than r from every edge, from the smooth-phase inversion; the solve alone
    # 0.0012 / 0.0014).
    setup = replace(SETUP, aperture="hexagonal")
    (full, inner), result = errors(setup, "deconvolve")
    (plain_full, plain_inner), _ = errors(setup, "plain")
    assert not result.fell_back
    assert full < 0.25 * plain_full and inner < plain_inner


def test_a_ten_percent_band_is_beyond_both_methods():
    # 5 wavelengths across 10 %: each one's lobe sits at B / (lambda F / n p), so the lobe is
    # smeared radially by +-5 % of B (+-10 pupil pixels) and the pupil scaled by +-5 %: no
    # monochromatic model fits.  Measured: plain 0.025 / 0.014 waves; the deconvolution's
    # kernel fit is not trusted and its guard returns the plain map, with a warning: its
    # misfit predicts 0.071 waves, beyond what the fit trusts (the map: 0.14 waves).  The
    # plain map returned is that of the frame tapered by apodization="auto" (0.5: the band
    # smears the central term's leak too), 4e-5 from the untapered one.
    setup = replace(SETUP, band=0.1)
    frame = hcipy_frames.frame(setup)
    plain = hcipy_frames.errors(retriever(setup, "plain").retrieve(frame), setup)
    with pytest.warns(UserWarning, match="not kept"):
        result = retriever(setup, "deconvolve").retrieve(frame)
    assert result.fell_back and result.apodization == 0.5
    assert result.acceptance.interior == "none: plain map"
    assert hcipy_frames.errors(result, setup) == pytest.approx(plain, rel=1e-3)
    assert plain[0] > 1 / 50


# Two unseen geometries of benchmarks/bench_geometry_study.py: a faint reference (R 0.4 m,
# r 30 mm, B 1.4 m, 0.65 um) and a detector that cuts the PSF wings close in (R 0.45 m,
# r 28 mm, B 1.5 m, 0.9 um, field of view 1.08 times the OTF's diameter).
FAINT = hcipy_frames.scaled_setup(0.40, 0.030, 1.40, 0.65e-6, 1.10)
CUT_WINGS = hcipy_frames.scaled_setup(0.45, 0.028, 1.50, 0.9e-6, 1.08, terms={6: 0.08, 10: 0.04})


def test_a_faint_reference_at_1e9_photons_meets_the_acceptance_by_the_rule_it_chooses():
    # Measured (seed 7; the solves alone): the Wiener weight 0.0033 / 0.0033 waves, the
    # default's choice (the discrepancy rule's solution) 0.0023 / 0.0017; plain 0.0066 / 0.0021.
    setup = replace(FAINT, photons=1e9, seed=7)
    (full, inner), result = errors(setup, "deconvolve")
    assert not result.fell_back and result.acceptance.rule == "discrepancy"
    assert full <= 1 / 300 and inner <= 0.003
    frame = hcipy_frames.frame(setup)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        # The solves compared: the interior's inversion, the same for both, is left out.
        wiener = retriever(setup, "deconvolve", regularization="wiener", interior=False)
        wiener = wiener.retrieve(frame)
        chosen = retriever(setup, "deconvolve", interior=False).retrieve(frame)
    assert wiener.acceptance.rule == "wiener"
    assert hcipy_frames.errors(wiener, setup)[1] > 1.3 * hcipy_frames.errors(chosen, setup)[1]


def test_a_detector_that_cuts_the_wings_is_tapered_by_default():
    # The central term leaks into the lobe (3e-4 of its amplitude outside the cut) and the
    # untapered deconvolution carries it into 0.0028 / 0.0028 waves; apodization="auto" sees
    # the leak and tapers: 0.0009 / 0.0003, the map read through the taper's square root
    # (0.0011 / 0.0006 read as solved: the detector's sharp band makes the hard pupil edge
    # ring at its edge frequency across the pupil, 99 % of that error's energy above 0.4
    # cycles per pixel).  (Plain is 0.0021 / 0.0001 here: astigmatism and trefoil are
    # harmonic, which the disk's average leaves unblurred inside R - r.)
    frame = hcipy_frames.frame(CUT_WINGS)
    tapered = retriever(CUT_WINGS, "deconvolve", interior=False)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        result = tapered.retrieve(frame)
    full, inner = hcipy_frames.errors(result, CUT_WINGS)
    assert not result.fell_back and result.apodization == 0.5
    assert full <= 1 / 300 and inner <= 0.0004
    # A detector that cuts the PSF is no periodic transform of the pupil grid: no
    # pixel-centre trial skips the kernel fit there.
    assert tapered.solver.finite_detector and result.calibration is not None
    # ... and the record says which model and kernel made the map: a finite detector's.
    assert result.acceptance.reference_model == "band-limited"
    assert result.acceptance.kernel == "fitted"
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        untapered = retriever(CUT_WINGS, "deconvolve", apodization=0.0, interior=False)
        untapered = untapered.retrieve(frame)
    assert untapered.apodization == 0.0
    assert hcipy_frames.errors(untapered, CUT_WINGS)[0] > 2 * full


#: The validator's V2 (val22): a binary aperture on HCIPy's 2.37 mm grid, 2x detector pixels,
#: a faint 45 mm reference and Noll 15-36, at 1e9 photons.
_HIGH_ORDERS = np.random.default_rng(22).normal(0, 0.012, 22)
BINARY_HIGH_ORDER = hcipy_frames.scaled_setup(
    0.35,
    0.045,
    1.12,
    1.2e-6,
    1.08,
    supersample=1,
    pixel_fine=2,
    step=2.37e-3,
    terms={4: 0.03, **{j: float(c) for j, c in zip(range(15, 37), _HIGH_ORDERS, strict=True)}},
    photons=1e9,
    seed=1,
)


def test_the_middle_weight_where_neither_rule_meets_the_acceptance():
    # Measured: Wiener 0.0036 / 0.0036 waves (the noise on the kernel's near-zero modes
    # undamped: rings), discrepancy 0.0040 / 0.0025 (the rim over-damped), the geometric
    # mean of their weights 0.0028 / 0.0026, which "auto" returns (val22's V2 frame: 0.0039
    # / 0.0040, 0.0045 / 0.0027, 0.0029 / 0.0027).
    setup = BINARY_HIGH_ORDER
    frame = hcipy_frames.frame(setup)
    errors = {}
    for rule in ("wiener", "discrepancy", "auto"):
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            result = retriever(setup, "deconvolve", regularization=rule, interior=False)
            result = result.retrieve(frame)
        assert not result.fell_back
        errors[rule] = hcipy_frames.errors(result, setup)
    assert result.acceptance.rule == "middle"
    assert errors["auto"][0] <= 1 / 300 and errors["auto"][1] <= 0.003
    assert errors["wiener"][0] > 1 / 300 and errors["discrepancy"][0] > 1 / 300


#: Tilt, defocus and astigmatism (Noll 2-6): harmonic up to defocus's constant, so the
#: reference disk's average leaves them exact inside R - r and plain's error there is its
#: rounding (the mean-value property: the average of a harmonic function over a disk is its
#: value at the centre; defocus's rho^2 adds r^2 / 2, a piston).
HARMONIC = {2: 0.04, 3: -0.03, 4: 0.08, 5: 0.05, 6: -0.04}


def _harmonic_errors(aperture: str):
    """(plain, deconvolved) (full, inner) errors and the deconvolved retrieval of a noiseless
    frame of ``HARMONIC`` on ``aperture``."""
    setup = replace(SETUP, aperture=aperture, terms=HARMONIC)
    (plain, _), (deconvolved, result) = (errors(setup, m) for m in ("plain", "deconvolve"))
    return plain, deconvolved, result


# Measured (plain full / inner, deconvolved full / inner): circular 0.0075 / 0.00004, 0.0015 /
# 0.00001; hexagonal 0.0062 / 0.00003, 0.0006 / 0.00002.
@pytest.mark.parametrize("aperture", ["circular", "hexagonal"])
def test_harmonic_aberrations_leave_plain_exact_inside_r_and_the_deconvolution_in_bounds(
    aperture,
):
    (plain_full, plain_inner), (full, inner), result = _harmonic_errors(aperture)
    assert plain_inner < 1e-4  # the mean-value property, against HCIPy's own Zernikes
    assert not result.fell_back and result.method == "deconvolve"
    assert full <= 1 / 300 and inner <= 0.003 and full < plain_full / 3
    # The record says which model and kernel made the map.
    assert result.acceptance.reference_model == "band-limited"
    assert result.acceptance.kernel == "fitted"


# Issue 22's "noiseless, below plain inside R - r": the deconvolution's own floor there
# (0.0009-0.0010 waves, its model's misfit of another simulator's lobe amplified on
# ill-conditioned modes, docs/methods.md §2.5) is far above plain's; the interior's
# smooth-phase inversion of the disk's average (optics/retrieval/interior.py) is used on these
# frames and measured 0.000011 and 0.000018 waves against plain's 0.000043 and 0.000029.
@pytest.mark.parametrize("aperture", ["circular", "hexagonal"])
def test_harmonic_aberrations_are_deconvolved_below_plain_inside_r(aperture):
    (plain_full, plain_inner), (full, inner), result = _harmonic_errors(aperture)
    assert not result.fell_back and result.acceptance.interior == "smooth-phase inversion"
    assert inner < plain_inner and full < plain_full
