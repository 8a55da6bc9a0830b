"""Two-mirror telescopes: the design equations against first-order ray data and published conics."""

import pytest

from tiwfs.configurations.telescope import Telescope, two_mirror_conics
from tiwfs.optics.pupil.apertures import CircularPupil, HexSegmentedPupil
from tiwfs.optics.pupil.support import PupilSupport
from tiwfs.optics.raytrace.paraxial import first_order
from tiwfs.optics.raytrace.system import OpticalSystem, Surface


def test_design_gives_the_requested_focal_length_and_back_focus():
    scope = Telescope.design(0.5, 5.0, 1.25, 0.25)
    system = OpticalSystem((*scope.mirrors(), Surface()), scope.diameter)
    data = first_order(system)
    assert data.efl == pytest.approx(5.0, rel=1e-12)
    # Focus 0.25 m behind M1: M2 sits at -d, so the image distance from M2 is d + 0.25.
    assert data.image_distance == pytest.approx(scope.separation + 0.25, rel=1e-12)
    assert scope.separation == pytest.approx((5.0 - 0.25) / (4 + 1))


def test_ritchey_chretien_conics_match_the_hubble_prescription():
    # Hubble: f1 = 5.52001 m, p = 0.61394 m, b = 6.40744 m (Laikin); K1 = -1.0022985, K2 = -1.4965.
    f1, d = 11.04002286 / 2, 4.906071
    p = f1 - d
    b = p * 0.679 / (0.679 - p)
    k1, k2 = two_mirror_conics("ritchey-chretien", b / p, (b - d) / f1)
    assert k1 == pytest.approx(-1.0022985, abs=2e-6)
    assert k2 == pytest.approx(-1.4965, abs=5e-4)
    assert two_mirror_conics("cassegrain", b / p, 0.0)[0] == -1.0


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"focal_length": 1.0}, "focal_length > primary_focal_length"),
        ({"back_focus": 6.0}, "back_focus 6.0 m puts M2"),
        ({"kind": "gregorian"}, "kind must be"),
    ],
)
def test_bad_designs_name_the_value(kwargs, message):
    values = {
        "diameter": 0.5,
        "focal_length": 5.0,
        "primary_focal_length": 1.25,
        "back_focus": 0.25,
        **kwargs,
    }
    with pytest.raises(ValueError, match=message):
        Telescope.design(**values)


def test_the_support_is_one_pupil_support_checked_where_it_is_made():
    # The telescope holds the frame's own support type; a bad obscuration is refused by it.
    with pytest.raises(ValueError, match=r"obscuration must lie in \[0, 1\) of R, got 1.2"):
        Telescope.design(0.5, 5.0, 1.25, 0.25, support=PupilSupport(obscuration=1.2))
    with pytest.raises(TypeError, match=r"support must be a PupilSupport, got \{'obscuration'"):
        Telescope.design(0.5, 5.0, 1.25, 0.25, support={"obscuration": 0.2})
    assert Telescope.design(0.5, 5.0, 1.25, 0.25).support == PupilSupport()


def test_the_pupil_support_is_the_support_inside_the_telescope_radius():
    spidered = PupilSupport(obscuration=0.25, spiders=4, spider_width=0.01)
    scope = Telescope.design(0.5, 5.0, 1.25, 0.25, support=spidered)
    assert scope.pupil_support() == CircularPupil(
        0.25, obscuration_radius=0.0625, spider_vanes=4, spider_width=0.01
    )
    assert scope.segment_count == 0
    segmented = PupilSupport(segment_rings=1, segment_gap=0.004)
    scope = Telescope.design(0.5, 5.0, 1.25, 0.25, support=segmented)
    assert scope.pupil_support() == HexSegmentedPupil.inscribed(0.25, 1, gap=0.004)
    assert scope.segment_count == 7
