"""The photon budget is the same for every sensor: the main pupil's photons, shared among frames.

The tiwfs reference hole adds its own area's light at the same photon density (docs/comparison.md);
everything else receives exactly the budget.  The frames themselves are checked to hold it.
"""

import math

import numpy as np
import pytest

from tiwfs.analysis.comparison.cases import build_case
from tiwfs.analysis.comparison.focal_plane_sensors import FocalPlaneSensor
from tiwfs.analysis.comparison.harness import applies, default_sensors
from tiwfs.analysis.comparison.tiwfs_sensors import reference_diameter, simulate_frames

PHOTONS = 1e7


@pytest.fixture(scope="module")
def case():
    return build_case("segments-0.5")


def expected_photons(sensor, case) -> float:
    """The budget, plus the reference hole's pi r^2 at the main pupil's density for tiwfs."""
    if not sensor.name.startswith("tiwfs"):
        return PHOTONS
    reference_area = math.pi * (reference_diameter(case) / 2) ** 2
    return PHOTONS * (1 + reference_area / case.transmitted_area)


def test_every_sensor_receives_the_same_budget(case):
    sensors = [s for s in default_sensors() if applies(s, case)]
    assert len(sensors) >= 6
    for sensor in sensors:
        result = sensor.measure(case, PHOTONS, np.random.default_rng(1))
        # The reference's sampled disk is within 3 % of pi r^2 (a 3-pixel radius).
        assert result.photons == pytest.approx(expected_photons(sensor, case), rel=0.003), sensor
        assert result.pixels > 0


def test_tiwfs_frames_hold_the_photons_they_report(case):
    steps = (0.0, math.pi / 2, math.pi, 3 * math.pi / 2)
    frames, received = simulate_frames(
        case, case.wavelength, PHOTONS, steps, np.random.default_rng(2)
    )
    total = sum(float(f.data.sum()) for f in frames)
    assert total == pytest.approx(received, rel=0.002)  # shot and read noise: ~1e-4
    assert received == pytest.approx(expected_photons(default_sensors()[0], case), rel=0.003)


def test_the_budget_must_be_positive(case):
    with pytest.raises(ValueError, match="photons must be a finite positive number, got -1"):
        FocalPlaneSensor("phase diversity", 1.0).measure(case, -1.0, np.random.default_rng(0))
