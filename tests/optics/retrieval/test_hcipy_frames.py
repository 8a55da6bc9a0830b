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


# Measured (plain full / inner; deconvolved full / inner): binary 0.0119 / 0.0044,
# 0.0020 / 0.0021; supersampled 0.0122 / 0.0044, 0.0020 / 0.0010; obscured + spiders
# 0.0130 / 0.0046, 0.0022 / 0.0012; pixel-integrated 0.0122 / 0.0044, 0.0021 / 0.0011.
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


# Measured (seed 7): 0.0029 / 0.0024 (circular), 0.0031 / 0.0026 (obscured + spiders); plain
# 0.0122 / 0.0042 and 0.0130 / 0.0045.
@pytest.mark.parametrize("aperture", ["circular", "obscured"])
def test_frames_at_1e9_photons_meet_the_acceptance(aperture):
    setup = replace(SETUP, aperture=aperture, photons=1e9, seed=7)
    (full, inner), result = errors(setup, "deconvolve")
    assert not result.fell_back
    assert full <= 1 / 300 and inner <= 0.003


def test_hexagonal_segments_are_retrieved_better_than_plain():
    # Measured: plain 0.0083 / 0.0037, deconvolved 0.0014 / 0.0017 (inner: the segments'
    # parts farther than r from every edge).
    setup = replace(SETUP, aperture="hexagonal")
    (full, inner), result = errors(setup, "deconvolve")
    (plain_full, plain_inner), _ = errors(setup, "plain")
    assert not result.fell_back
    assert full < 0.25 * plain_full and inner < plain_inner


def test_a_ten_percent_band_is_beyond_both_methods():
    # 5 wavelengths across 10 %: each one's lobe sits at B / (lambda F / n p), so the lobe is
    # smeared radially by +-5 % of B (+-10 pupil pixels) and the pupil scaled by +-5 %: no
    # monochromatic model fits.  Measured: plain 0.025 / 0.014 waves; the deconvolution's
    # kernel fit is not trusted and its guard returns the plain map, with a warning.
    setup = replace(SETUP, band=0.1)
    frame = hcipy_frames.frame(setup)
    plain = hcipy_frames.errors(retriever(setup, "plain").retrieve(frame), setup)
    with pytest.warns(UserWarning, match="not kept"):
        result = retriever(setup, "deconvolve").retrieve(frame)
    assert result.fell_back and hcipy_frames.errors(result, setup) == pytest.approx(plain)
    assert plain[0] > 1 / 50
