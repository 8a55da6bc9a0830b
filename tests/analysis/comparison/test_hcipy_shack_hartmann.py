"""The HCIPy reference row (skipped without HCIPy): HCIPy's optics and estimator, our solve.

Truths: the row's lenslets are the Shack-Hartmann row's; HCIPy's frame read by our own
centroider gives our row's map (two independent optics, one wavefront); HCIPy's plain centre
of gravity over the whole lenslet underestimates the slopes (the sinc^2 wings cut by the
lenslet's edge: 0.02 to 0.05 lambda f / d, docs/comparison_shack_hartmann.md), so its map is
the wavefront scaled by a little less than one; a piston has no slope.
"""

import numpy as np
import pytest

pytest.importorskip("hcipy")
# HCIPy 0.7's Shack-Hartmann estimator still calls scipy.ndimage.measurements (deprecated):
# its warning, not ours.
pytestmark = pytest.mark.filterwarnings("ignore:Please import `sum`:DeprecationWarning")

from tiwfs.analysis.comparison.cases import build_case  # noqa: E402
from tiwfs.analysis.comparison.hcipy_shack_hartmann import HcipyShackHartmannSensor  # noqa: E402
from tiwfs.analysis.comparison.shack_hartmann_sensor import ShackHartmannSensor  # noqa: E402


def gain_and_error(case, phase) -> tuple[float, float]:
    """Least-squares scale of the map against the truth, and the error RMS (waves)."""
    inside = case.support & np.isfinite(phase)
    truth = case.phase[inside] - case.phase[inside].mean()
    measured = phase[inside] - phase[inside].mean()
    return float(measured @ truth / (truth @ truth)), float(np.std(measured - truth) / (2 * np.pi))


@pytest.fixture(scope="module")
def sensor():
    return HcipyShackHartmannSensor()


def test_hcipy_optics_through_our_centroider_give_our_map(sensor):
    case = build_case("table1-case1")
    built = sensor._set_up(case)
    ours = built["retriever"].retrieve(built["image"])
    gain, error = gain_and_error(case, ours.phase)
    assert gain == pytest.approx(1.0, abs=0.05)
    assert error < 0.02  # our row on our own spots: 0.008


def test_hcipys_estimator_measures_the_wavefront_a_little_short(sensor):
    case = build_case("table1-case2")
    result = sensor.measure(case, 1e12, np.random.default_rng(0))
    gain, error = gain_and_error(case, result.phase)
    assert 0.85 < gain < 1.0
    assert error < 0.05
    assert result.photons == 1e12 and result.failure is None
    assert result.pixels == ShackHartmannSensor().pixels ** 2 * 16**2


def test_segment_pistons_are_invisible_to_it_too(sensor):
    case = build_case("segments-0.5")
    result = sensor.measure(case, 1e10, np.random.default_rng(0))
    truth_rms = np.std(case.phase[case.support]) / (2 * np.pi)
    _, error = gain_and_error(case, result.phase)
    assert error > 0.9 * truth_rms


def test_only_a_zonal_model_frame_design_is_reused():
    with pytest.raises(ValueError, match="zonal"):
        HcipyShackHartmannSensor(ShackHartmannSensor(reconstructor="modal"))
