"""The Frame's own checks and the support it records."""

import numpy as np
import pytest

from tiwfs.optics.io.frame import Frame
from tiwfs.optics.pupil.apertures import CircularPupil, HexSegmentedPupil
from tiwfs.optics.pupil.sampling import Geometry
from tiwfs.optics.pupil.support import PupilSupport

GEOMETRY = Geometry(0.25, 0.025, 1.0)


def frame(**changes):
    kwargs = dict(
        data=np.ones((8, 8), np.float32),
        wavelength=632.8e-9,
        focal_length=5.0,
        pixel_pitch=1e-6,
        geometry=GEOMETRY,
    )
    return Frame(**{**kwargs, **changes})


def test_without_a_recorded_support_the_aperture_is_the_disk_of_pupdiam_over_2():
    plain = frame()
    assert plain.support == PupilSupport()
    assert plain.aperture == CircularPupil(0.25)


def test_the_aperture_follows_the_recorded_support():
    segmented = frame(support=PupilSupport(segment_rings=2, segment_gap=0.004))
    assert segmented.aperture == HexSegmentedPupil.inscribed(0.25, 2, gap=0.004)
    obscured = frame(support=PupilSupport(obscuration=0.2))
    assert obscured.aperture == CircularPupil(0.25, obscuration_radius=0.05)


def test_support_must_be_a_pupil_support():
    with pytest.raises(TypeError, match="support must be a PupilSupport"):
        frame(support={"obscuration": 0.2})
