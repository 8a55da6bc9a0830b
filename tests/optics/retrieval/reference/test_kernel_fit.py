"""Self-calibration (:mod:`tiwfs.optics.retrieval.reference.kernel_fit`): a header whose
BASELINE is 1 % off or whose REFDIAM is 10 % off is fitted, reported and warned of, naming the
card; one too far off is refused.

The frames are our simulator's grey-edged ones (8 x 8 sub-pixels, as ``tiwfs simulate
--oversample 8``) on a 512-pixel detector, a 96-pixel pupil (R = 0.25 m, r = 0.025 m,
B = 1 m, lambda = 1 um), issue 14's Zernike mix; the map with the wrong header is compared
with the map the right header gives (the issue's acceptance: within lambda/300 RMS).
"""

import warnings
from dataclasses import replace

import numpy as np
import pytest
from instrument_frames import TERMS, zernike_opd

from tiwfs.optics.propagation.imaging import psf
from tiwfs.optics.propagation.two_arm import two_arm_pupil
from tiwfs.optics.pupil.sampling import Geometry, Sampling
from tiwfs.optics.retrieval.retriever import (
    DeconvolutionWarning,
    HeaderGeometryWarning,
    Retriever,
)

WAVELENGTH, FOCAL = 1e-6, 5.0
RADIUS, REF_RADIUS, BASELINE = 0.25, 0.025, 1.0
PIXEL = 2 * RADIUS / 96
GEOMETRY = Geometry(RADIUS, REF_RADIUS, BASELINE)
SAMPLING = Sampling.from_pupil_pixel(512, WAVELENGTH, FOCAL, PIXEL)
opd = zernike_opd(TERMS, WAVELENGTH, RADIUS)


@pytest.fixture(scope="module")
def frame():
    pupil = two_arm_pupil(SAMPLING.n, PIXEL, GEOMETRY, main_opd=opd, oversample=8)
    return psf(pupil, SAMPLING).astype(np.float64)


@pytest.fixture(scope="module")
def right(frame):
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # the right header: nothing to warn of
        return Retriever(GEOMETRY, SAMPLING, "deconvolve").retrieve(frame)


def difference(result, other) -> float:
    """RMS (waves, piston removed) of two maps on their common support."""
    assert np.allclose(result.x, other.x) and np.allclose(result.y, other.y)
    both = result.mask & other.mask
    delta = (result.wfe - other.wfe)[both] / WAVELENGTH
    return float(np.std(delta))


@pytest.mark.parametrize(
    ("card", "header"),
    [
        ("BASELINE", replace(GEOMETRY, baseline=1.01 * BASELINE)),
        ("BASELINE", replace(GEOMETRY, baseline=0.99 * BASELINE)),
        # 3.5 pupil pixels: the lobe read at the header's baseline misfits any kernel and
        # the fit there is not trusted (before: the header's kernel kept, silently, the map
        # 0.12 waves from the right header's, val22 F8); the lobe is read again at the
        # fitted baseline and fitted there (measured: 0.0017 waves from the right map).
        ("BASELINE", replace(GEOMETRY, baseline=1.018 * BASELINE)),
        ("REFDIAM", replace(GEOMETRY, reference_radius=1.1 * REF_RADIUS)),
        ("REFDIAM", replace(GEOMETRY, reference_radius=0.9 * REF_RADIUS)),
    ],
)
def test_a_wrong_header_is_fitted_reported_and_named(frame, right, card, header):
    with pytest.warns(HeaderGeometryWarning, match=card):
        result = Retriever(header, SAMPLING, "deconvolve").retrieve(frame)
    assert not result.fell_back
    # Measured: 0.00002-0.00003 waves from the right header's map (the error against the
    # truth 0.0010 either way), the baseline to 2e-6 m, the radius to 0.1 %.
    assert difference(result, right) < 1 / 300
    fit = result.calibration
    assert fit.baseline == pytest.approx(BASELINE, abs=0.05 * PIXEL)
    assert fit.radius == pytest.approx(REF_RADIUS, rel=3e-3)
    assert fit.nominal_radius == header.reference_radius
    assert fit.as_dict()["header_note"] is not None


def test_without_the_fit_the_same_header_changes_the_map(frame, right):
    # What the fit prevents (issue 22: 0.08 waves from a 1 % baseline error, silently).
    header = replace(GEOMETRY, baseline=1.01 * BASELINE)
    wrong = Retriever(header, SAMPLING, "deconvolve", self_calibration=False).retrieve(frame)
    assert wrong.calibration is None and difference(wrong, right) > 1 / 50


def test_the_right_header_is_kept(right):
    fit = right.calibration
    assert fit is not None and fit.header_note() is None
    assert fit.shift_pixels < 0.01 and abs(fit.parameters.radius_percent) < 0.2


def test_a_header_beyond_the_fits_reach_is_named(frame):
    # 3 % of B is 5.8 pupil pixels, beyond the 4 the fit may move the reference: the fit runs
    # to its bound without explaining the frame, is not kept, and the warning names the
    # card; the guard returns the plain map, with its own warning.
    header = replace(GEOMETRY, baseline=1.03 * BASELINE)
    with pytest.warns(HeaderGeometryWarning, match="BASELINE"), warnings.catch_warnings():
        warnings.simplefilter("ignore", DeconvolutionWarning)
        result = Retriever(header, SAMPLING, "deconvolve").retrieve(frame)
    assert result.fell_back and result.calibration is None


@pytest.mark.parametrize(
    ("card", "header", "stated"),
    [
        # 3.8 pupil pixels: the fit ends on its 4-pixel bound, not kept; before, the header's
        # kernel map was kept with a warning, 0.115 waves from the right header's (measured).
        ("BASELINE / BASEANGL", replace(GEOMETRY, baseline=1.02 * BASELINE), "baseline 1.02 m"),
        ("REFDIAM", replace(GEOMETRY, reference_radius=1.25 * REF_RADIUS), "radius 0.03125 m"),
    ],
)
def test_a_header_the_fit_cannot_reach_is_refused_naming_the_card_and_values(
    frame, card, header, stated
):
    with pytest.raises(ValueError) as refused, warnings.catch_warnings():
        warnings.simplefilter("ignore", HeaderGeometryWarning)
        Retriever(header, SAMPLING, "deconvolve").retrieve(frame)
    message = str(refused.value)
    assert card in message and stated in message
    assert "the fit stopped at baseline" in message  # where the fit ended, on its bound


def test_a_noiseless_frame_without_misfit_reports_its_error_as_not_estimated(frame, right):
    # The header's kernel, unfitted, 1 % off in baseline: a misfit within the model's floor
    # and no noise to bootstrap; the guard used to print "estimated error 0 waves" for a map
    # 0.040 waves from the right header's (measured).
    header = replace(GEOMETRY, baseline=1.01 * BASELINE)
    wrong = Retriever(header, SAMPLING, "deconvolve", self_calibration=False).retrieve(frame)
    verdict = wrong.acceptance
    assert verdict.misfit == 0 and not verdict.estimated
    assert "error not estimated (noiseless frame" in verdict.reason
    assert "estimated error 0 " not in verdict.reason
    summary = verdict.summary()
    assert summary["deconvolved_error_waves"] is None
    assert summary["deconvolved_error_estimated"] is False
    # A misfit above the floor is a measurement, and is reported as one.
    assert right.acceptance.estimated and right.acceptance.deconvolved_error[0] > 0
    assert right.acceptance.summary()["deconvolved_error_waves"][0] > 0
