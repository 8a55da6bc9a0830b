"""The comparison's wavefronts against their definitions (Table 1, the segment draw, defocus)."""

import math

import numpy as np
import pytest

from tiwfs.analysis.comparison.cases import DEFAULT_CASES, QUICK_CASES, build_case


def waves(case):
    values = case.phase[case.support] / (2 * math.pi)
    return float(np.ptp(values)), float(np.std(values))


def test_table1_case1_is_the_published_one_wave_defocus():
    case = build_case("table1-case1")
    ptv, rms = waves(case)
    assert (ptv, rms) == pytest.approx((0.983, 0.283), abs=0.003)  # Table 1's reference
    assert case.wavelength == 0.6328e-6 and case.segments is None


def test_segment_cases_have_18_segments_and_pistons_within_their_range():
    for amplitude in (0.5, 2.0):
        case = build_case(f"segments-{amplitude}")
        assert case.name == f"segments-{amplitude:.1f}"
        assert len(case.segments.centres) == 18
        x, y = case.grid.coordinates()
        labels = case.segments.labels(x, y)
        pistons = [np.unique(case.phase[labels == k]) for k in range(18)]
        assert all(len(p) == 1 for p in pistons)  # pure pistons, one value per segment
        values = np.array([p[0] for p in pistons]) / (2 * math.pi)
        assert np.abs(values).max() <= amplitude and np.abs(values).max() > 0.7 * amplitude


def test_defocus_case_has_its_ptv():
    assert waves(build_case("defocus-8.0"))[0] == pytest.approx(8.0, rel=1e-12)


def test_default_and_quick_cases_build():
    assert set(QUICK_CASES) <= set(DEFAULT_CASES)
    assert [build_case(name).name for name in QUICK_CASES] == list(QUICK_CASES)


@pytest.mark.parametrize(
    "name, message",
    [("table1-case5", "none of table1-case1"), ("defocus--1", "must be > 0"), ("x", "none of")],
)
def test_bad_case_names_are_refused_by_name(name, message):
    with pytest.raises(ValueError, match=message) as error:
        build_case(name)
    assert repr(name) in str(error.value)
