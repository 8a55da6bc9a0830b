"""Diffraction gratings against the grating equation n' sin(theta') = n sin(theta) + m lambda f,
the flat diffracted wavefront, evanescent orders, and the .zmx DGRATING surface."""

import math

import numpy as np
import pytest

from tiwfs.optics.raytrace.launch import launch
from tiwfs.optics.raytrace.materials import ConstantIndex
from tiwfs.optics.raytrace.surfaces import Grating, Shape
from tiwfs.optics.raytrace.system import EVANESCENT, OpticalSystem, Surface
from tiwfs.optics.raytrace.wavefront import pupil_map
from tiwfs.optics.raytrace.zemax import parse_zmx
from tiwfs.optics.raytrace.zemax_export import format_zmx

WAVELENGTH = 550e-9


def flat_grating(order, frequency=2e5, mirror=False, n_after=1.0):
    """A plane grating (the stop), then an image plane 50 mm along the axis."""
    surface = Surface(
        Shape(),
        -0.05 if mirror else 0.05,
        ConstantIndex(n_after),
        mirror=mirror,
        stop=True,
        grating=Grating(frequency, order),
    )
    image = Surface(medium=ConstantIndex(n_after))  # no refraction after the grating's
    return OpticalSystem((surface, image), 0.01, (WAVELENGTH,))


@pytest.mark.parametrize("order", [-2, -1, 1, 3])
@pytest.mark.parametrize("incidence", [0.0, 12.0])
@pytest.mark.parametrize(("mirror", "n_after"), [(False, 1.0), (False, 1.5), (True, 1.0)])
def test_the_diffracted_ray_obeys_the_grating_equation(order, incidence, mirror, n_after):
    system = flat_grating(order, mirror=mirror, n_after=n_after)
    ray = launch(system, [0.0], [0.0], (0.0, math.radians(incidence)))
    dx, dy, dz = (c[0] for c in ray.direction)
    sine = math.sin(math.radians(incidence)) + order * WAVELENGTH * 2e5
    assert n_after * dy == pytest.approx(sine, abs=1e-14)  # the lines lie along x: y bends
    assert dx == 0.0 and math.hypot(dy, dz) == pytest.approx(1.0, abs=1e-15)
    assert (dz < 0) == mirror  # a reflection grating sends the light back


def test_the_diffracted_plane_wave_stays_plane():
    # the order's phase m lambda f y makes up for the path differences across the lines
    wavefront = pupil_map(flat_grating(1), 32, (0.0, math.radians(5.0)))
    assert np.abs(wavefront.opd[wavefront.mask]).max() < 1e-15


def test_an_order_beyond_90_degrees_is_evanescent():
    ray = launch(flat_grating(10), [0.0], [0.0])  # m lambda f = 1.1
    assert not ray.valid[0] and ray.failure[0] == EVANESCENT


def test_a_curved_reflection_grating_focuses_its_order_where_the_mirror_would():
    """On a concave substrate the tangential kick is along y's projection on the surface;
    for order 0 the grating is the mirror: the same rays."""
    shape = Shape.from_radius(-0.2)
    mirror = Surface(shape, -0.1, mirror=True, stop=True)
    grating = Surface(shape, -0.1, mirror=True, stop=True, grating=Grating(3e5, 0))
    xs, ys = np.array([0.0, 0.003, -0.002]), np.array([0.0, 0.001, 0.004])
    plain = launch(OpticalSystem((mirror, Surface()), 0.01, (WAVELENGTH,)), xs, ys)
    ruled = launch(OpticalSystem((grating, Surface()), 0.01, (WAVELENGTH,)), xs, ys)
    for a, b in zip(plain.position, ruled.position, strict=True):
        assert np.allclose(a, b, rtol=0, atol=1e-15)


def test_a_dgrating_surface_is_read_in_lines_per_micrometre_and_written_back():
    text = (
        "MODE SEQ\nUNIT MM X W X CM MR CPMM\nENPD 15\nFTYP 0 0 1 1 0 0 0\nXFLN 0\nYFLN 0\n"
        "WAVM 1 0.55 1\nPWAV 1\nSURF 0\n  DISZ INFINITY\nSURF 1\n  STOP\n  TYPE DGRATING\n"
        '  CURV 0.0 0 0 0 0 ""\n  PARM 1 0.2\n  PARM 2 -1\n  DISZ 30\nSURF 2\n  DISZ 0\n'
    )
    system = parse_zmx(text, "grating.zmx")
    grating = system.surfaces[0].grating
    assert (grating.frequency, grating.order) == (pytest.approx(2e5, rel=1e-15), -1.0)
    again = parse_zmx(format_zmx(system), "again.zmx")
    assert again.surfaces[0].grating == grating
    ray = launch(system, [0.0], [0.0])
    assert ray.direction[1][0] == pytest.approx(-0.55e-6 * 2e5, abs=1e-15)
