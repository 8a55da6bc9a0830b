"""Ray aiming: the aimed chief ray crosses the stop's centre, where the paraxially aimed one
of a lens with large pupil aberration misses it; on axis nothing changes."""

import math
from dataclasses import replace

import numpy as np
import pytest

from tiwfs.optics.raytrace.aiming import aim
from tiwfs.optics.raytrace.launch import launch
from tiwfs.optics.raytrace.materials import ConstantIndex
from tiwfs.optics.raytrace.surfaces import Shape
from tiwfs.optics.raytrace.system import OpticalSystem, Surface
from tiwfs.optics.raytrace.wavefront import pupil_map


def retrofocus(aiming: bool) -> OpticalSystem:
    """A strong negative meniscus 15 mm before a plane stop, then a positive lens."""
    glass = ConstantIndex(1.7)
    elements = (
        Surface(Shape(1 / 0.030), 0.003, glass),
        Surface(Shape(1 / 0.010), 0.015),
        Surface(Shape(), 0.005, stop=True),
        Surface(Shape(1 / 0.040), 0.006, glass),
        Surface(Shape(-1 / 0.040), 0.030),
        Surface(),
    )
    return OpticalSystem(elements, 0.004, (550e-9,), ray_aiming=aiming)


def stop_crossing(system: OpticalSystem, field) -> np.ndarray:
    """Where the chief ray crosses the stop, in the stop's own frame (metres)."""
    ray = launch(system, [0.0], [0.0], field, apertures=False, record=True)
    frame = system.frames[system.stop_index]
    hit = frame.inverse().to_global(tuple(p[0] for p in ray.path[system.stop_index]))
    return np.array(hit[:2], dtype=float)


@pytest.mark.parametrize("angle", [10.0, 30.0])
def test_the_aimed_chief_ray_crosses_the_stop_at_its_centre(angle):
    field = (0.0, math.radians(angle))
    assert np.abs(stop_crossing(retrofocus(False), field)).max() > 5e-6
    assert np.abs(stop_crossing(retrofocus(True), field)).max() < 1e-13


def test_aiming_changes_nothing_on_axis_and_only_shifts_the_beam_off_axis():
    on_axis = [pupil_map(retrofocus(a), 16).opd for a in (False, True)]
    assert np.array_equal(*on_axis)
    field = (math.radians(5.0), math.radians(20.0))
    aimed = retrofocus(True)
    shift_x, shift_y = aim(aimed, np.zeros(1), np.zeros(1), field, 550e-9)
    assert abs(shift_y[0]) > 1e-5
    xs, ys = np.array([0.0, 0.001, -0.002]), np.array([0.0, 0.0015, 0.001])
    moved = launch(aimed, xs, ys, field)
    # the unaimed rays started from the points moved by that one shift
    start = launch(replace(aimed, ray_aiming=False), xs + shift_x, ys + shift_y, field)
    for a, b in zip(moved.position, start.position, strict=True):
        assert np.array_equal(a, b)


def test_an_obscured_stop_does_not_stop_the_aimed_chief_ray():
    # a central obscuration on the stop (a telescope's, or a baffle) blocks its centre: the
    # chief ray aiming looks for must still be found there, as without the obscuration
    from tiwfs.optics.raytrace.surfaces import CircularAperture

    field = (0.0, math.radians(10.0))
    clear = retrofocus(True)
    obscured = clear.replace_surface(2, aperture=CircularAperture(0.003, 0.001))
    assert np.abs(stop_crossing(obscured, field)).max() < 1e-13
    np.testing.assert_array_equal(stop_crossing(obscured, field), stop_crossing(clear, field))
