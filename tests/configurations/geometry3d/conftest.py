"""Shared systems: the paper's Fizeau layout and a bench of every element kind."""

import math

import pytest

from tiwfs.configurations.fizeau import FizeauLayout
from tiwfs.configurations.telescope import Telescope
from tiwfs.optics.pupil.support import PupilSupport
from tiwfs.optics.raytrace.materials import glass
from tiwfs.optics.raytrace.surfaces import CircularAperture, RectangularAperture, Shape
from tiwfs.optics.raytrace.system import CoordinateBreak, OpticalSystem, Surface


@pytest.fixture(scope="module")
def arms():
    telescope = Telescope.design(0.5, 5.0, 1.25, 0.25, support=PupilSupport(obscuration=0.25))
    return FizeauLayout(telescope=telescope, baseline=1.0, reference_radius=0.025).arms


@pytest.fixture
def bench() -> OpticalSystem:
    """Lens, dummy, coordinate break, rectangular 45-degree fold, annular paraboloid, image."""
    return OpticalSystem(
        (
            Surface(Shape.from_radius(0.5), 0.008, glass("N-BK7"), stop=True, name="L1"),
            Surface(Shape.from_radius(-0.5), 0.05),
            Surface(Shape(), 0.05),
            CoordinateBreak(name="break"),
            Surface(
                Shape(),
                -0.1,
                mirror=True,
                tilt=(math.pi / 4, 0.0, 0.0),
                after="fold",
                aperture=RectangularAperture(0.03, 0.035),
                name="fold",
            ),
            Surface(
                Shape.from_radius(0.4, -1.0),
                0.15,
                mirror=True,
                aperture=CircularAperture(0.03, 0.008),
                name="M",
            ),
            Surface(name="image"),
        ),
        0.04,
    )
