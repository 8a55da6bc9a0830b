"""The Shack-Hartmann row of the comparison on the comparison's own cases.

Truths: a sensor of slopes sees no segment piston (a piston has no slope), so its error on
the segmented pupil is the pistons' own RMS; a defocus small enough for the lenslets is
measured, one too large is reported out of range; the frame receives the photon budget.
"""

import numpy as np
import pytest

from tiwfs.analysis.comparison.cases import build_case
from tiwfs.analysis.comparison.sensors import DETECTOR
from tiwfs.analysis.comparison.shack_hartmann_sensor import ShackHartmannSensor
from tiwfs.optics.propagation.detector import Detector
from tiwfs.optics.sensors.shack_hartmann_spots import expose_spots


def error_waves(case, phase) -> float:
    """RMS of the retrieved minus the true phase over the support, piston removed (waves)."""
    residual = (phase - case.phase)[case.support]
    return float(np.std(residual) / (2 * np.pi))


@pytest.fixture(scope="module")
def noiseless():
    return ShackHartmannSensor(detector=Detector.ideal())


def test_the_frame_receives_the_photon_budget_and_reports_it():
    case = build_case("table1-case1")
    sensor = ShackHartmannSensor()
    result = sensor.measure(case, 1e6, np.random.default_rng(0))
    assert result.photons == 1e6
    assert result.pixels == (16 * 12) ** 2
    geometry = sensor.retriever(case).geometry
    exposure = expose_spots(geometry, case.phase, case.wavelength, 1e6, DETECTOR, rng=0)
    # Every transmitted photon enters the lenslets; only far sinc^2 wings miss the detector.
    assert 0.95e6 < exposure.electrons_expected.sum() <= 1e6 * (1 + 1e-9)


def test_same_seed_same_measurement():
    case = build_case("table1-case1")
    sensor = ShackHartmannSensor()
    first = sensor.measure(case, 1e5, np.random.default_rng(4)).phase
    again = sensor.measure(case, 1e5, np.random.default_rng(4)).phase
    np.testing.assert_array_equal(first, again)


@pytest.mark.parametrize("reconstructor", ["zonal", "modal"])
def test_segment_pistons_are_invisible_to_slopes(reconstructor):
    case = build_case("segments-0.5")
    sensor = ShackHartmannSensor(reconstructor=reconstructor, detector=Detector.ideal())
    result = sensor.measure(case, 1e9, np.random.default_rng(0))
    truth_rms = np.std(case.phase[case.support]) / (2 * np.pi)
    assert truth_rms > 0.2
    # The error is (nearly) the pistons themselves: the map has lost them.
    assert error_waves(case, result.phase) > 0.9 * truth_rms
    assert result.failure is None  # nothing tells the sensor it missed them


def test_a_small_defocus_is_measured_and_a_large_one_is_out_of_range(noiseless):
    small = build_case("defocus-2.0")
    result = noiseless.measure(small, 1e9, np.random.default_rng(0))
    assert result.failure is None
    assert error_waves(small, result.phase) < 0.03  # of a 2-wave PTV (0.58 RMS) defocus
    large = noiseless.measure(build_case("defocus-16.0"), 1e9, np.random.default_rng(0))
    assert large.failure.startswith("out of dynamic range")


def test_photon_noise_grows_the_error():
    case = build_case("table1-case1")
    sensor = ShackHartmannSensor()
    faint, bright = (
        error_waves(case, sensor.measure(case, photons, np.random.default_rng(1)).phase)
        for photons in (1e4, 1e7)
    )
    assert faint > 2 * bright


def test_a_bad_configuration_is_refused_naming_it():
    with pytest.raises(ValueError, match="reconstructor must be one of zonal, modal, got 'fried'"):
        ShackHartmannSensor(reconstructor="fried")
    with pytest.raises(ValueError, match="subapertures must lie in \\[2, 128\\], got 200"):
        ShackHartmannSensor(subapertures=200)
    with pytest.raises(
        ValueError, match="centroid_window must be None or in \\[1, 12\\] pixels, got 0"
    ):
        ShackHartmannSensor(centroid_window=0)
    with pytest.raises(ValueError, match="photons must be a finite number > 0, got -1.0"):
        ShackHartmannSensor().measure(build_case("defocus-2.0"), -1.0, np.random.default_rng(0))
