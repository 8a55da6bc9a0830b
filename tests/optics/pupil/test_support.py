"""The main pupil's support as data, and the aperture it stands for."""

import numpy as np
import pytest

from tiwfs.optics.pupil.apertures import CircularPupil, HexSegmentedPupil
from tiwfs.optics.pupil.grid import PupilGrid
from tiwfs.optics.pupil.support import PupilSupport

R = 0.25


def test_a_clear_support_is_the_disk_of_radius_r():
    assert PupilSupport().aperture(R) == CircularPupil(R)
    assert PupilSupport().nonzero() == {}


def test_obscuration_is_a_fraction_of_the_radius_and_spiders_block_their_vanes():
    support = PupilSupport(obscuration=0.3, spiders=4, spider_width=0.01)
    aperture = support.aperture(R)
    assert aperture.obscuration_radius == pytest.approx(0.3 * R, rel=1e-15)
    x, y = PupilGrid(101, 2 * R / 100).mesh()
    inside = aperture.inside(x, y)
    rho = np.hypot(x, y)
    assert not inside[rho < 0.29 * R].any()  # the obscuration
    on_vane = (np.abs(y) < 0.004) & (x > 0.35 * R) & (rho < 0.95 * R)  # vane 0 along +x
    assert on_vane.any() and not inside[on_vane].any()
    clear = (rho > 0.35 * R) & (rho < 0.95 * R) & (np.abs(x) > 0.01) & (np.abs(y) > 0.01)
    assert inside[clear].all()
    assert support.nonzero() == {"obscuration": 0.3, "spiders": 4, "spider_width": 0.01}


def test_segments_give_the_inscribed_hexagonal_pupil():
    support = PupilSupport(segment_rings=1, segment_gap=0.005)
    aperture = support.aperture(R)
    assert aperture == HexSegmentedPupil.inscribed(R, 1, gap=0.005)
    assert aperture.outer_radius == pytest.approx(R, rel=1e-9)
    assert len(aperture.centres) == 7


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"obscuration": 1.0}, r"obscuration must lie in \[0, 1\) of R, got 1.0"),
        ({"obscuration": -0.1}, "obscuration"),
        ({"spiders": -1}, "spiders must be an integer >= 0, got -1"),
        ({"spiders": 2.0, "spider_width": 0.01}, "spiders must be an integer"),
        ({"segment_rings": True}, "segment_rings must be an integer"),
        ({"spider_width": -0.01}, "spider_width must be finite and >= 0 m, got -0.01"),
        ({"segment_gap": float("nan")}, "segment_gap must be finite"),
        ({"spiders": 3}, "spider_width must be > 0 m with 3 spiders, got 0.0"),
    ],
)
def test_bad_supports_are_refused(kwargs, match):
    with pytest.raises(ValueError, match=match):
        PupilSupport(**kwargs)
