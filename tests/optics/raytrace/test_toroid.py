"""Toroids and cylinders against the surfaces they reduce to: a toroid whose radius of rotation
equals its section's radius is a sphere; a cylinder's y-z section is the sphere's, its x-z
section a plane; a toroid's x-z section is a circle of the radius of rotation."""

import math

import numpy as np
import pytest

from tiwfs.optics.io.toml_input import InputError
from tiwfs.optics.raytrace.launch import launch
from tiwfs.optics.raytrace.materials import ConstantIndex
from tiwfs.optics.raytrace.surfaces import Shape
from tiwfs.optics.raytrace.system import OpticalSystem, Surface
from tiwfs.optics.raytrace.toroid import Toroid
from tiwfs.optics.raytrace.zemax import parse_zmx
from tiwfs.optics.raytrace.zemax_export import format_zmx

GLASS = ConstantIndex(1.5)


def lens(front) -> OpticalSystem:
    """``front`` (a shape), 4 mm of glass, a plane back, the image 50 mm on."""
    elements = (Surface(front, 0.004, GLASS, stop=True), Surface(Shape(), 0.05), Surface())
    return OpticalSystem(elements, 0.01, (550e-9,))


def rays(system, xs, ys, field=(0.0, 0.0)):
    result = launch(system, np.asarray(xs), np.asarray(ys), field)
    return np.array(result.position), np.array(result.direction), result.valid


SKEW = (np.array([0.0, 0.003, -0.002, 0.004]), np.array([0.0, 0.001, 0.0035, -0.002]))


@pytest.mark.parametrize("radius", [0.02, -0.03])
def test_a_toroid_rotated_about_its_own_centre_is_a_sphere(radius):
    sphere = rays(lens(Shape(1 / radius)), *SKEW, (0.01, 0.02))
    torus = rays(lens(Toroid(1 / radius, 0.0, (), radius)), *SKEW, (0.01, 0.02))
    for a, b in zip(sphere, torus, strict=True):
        assert np.allclose(a, b, rtol=0, atol=1e-13)


def test_a_cylinder_is_the_sphere_in_y_and_flat_in_x():
    cylinder = lens(Toroid(1 / 0.02, 0.0, (), math.inf))
    ys = np.array([0.0, 0.002, -0.004])
    meridional = rays(cylinder, np.zeros(3), ys)
    sphere = rays(lens(Shape(1 / 0.02)), np.zeros(3), ys)
    for a, b in zip(meridional, sphere, strict=True):
        assert np.allclose(a, b, rtol=0, atol=1e-15)
    xs = np.array([0.001, -0.004])
    sagittal = rays(cylinder, xs, np.zeros(2))
    flat = rays(lens(Shape()), xs, np.zeros(2))
    for a, b in zip(sagittal, flat, strict=True):
        assert np.allclose(a, b, rtol=0, atol=1e-15)


def test_a_toroids_x_z_section_is_a_circle_of_the_rotation_radius():
    torus = Toroid(1 / 0.05, -0.5, (2.0,), 0.03)
    x = np.linspace(-0.004, 0.004, 9)
    assert np.allclose(torus.sag(x, 0.0 * x), 0.03 - np.sqrt(0.03**2 - x**2), atol=1e-16)
    sagittal = rays(lens(torus), x, np.zeros(9))
    circle = rays(lens(Shape(1 / 0.03)), x, np.zeros(9))
    for a, b in zip(sagittal, circle, strict=True):
        assert np.allclose(a, b, rtol=0, atol=1e-13)


def test_skew_rays_meet_the_toroid_and_leave_by_snells_law():
    torus = Toroid(1 / 0.05, -0.5, (2.0, -300.0), 0.03)
    p = (np.array([0.003, -0.002]), np.array([0.002, 0.0035]), np.array([-0.01, -0.01]))
    d = np.array([[0.05, -0.03], [0.02, 0.04], [0.0, 0.0]])
    d[2] = np.sqrt(1 - d[0] ** 2 - d[1] ** 2)
    t, hit = torus.intersect(p, tuple(d))
    assert hit.all()
    x, y, z = (p[i] + t * d[i] for i in range(3))
    assert np.allclose(z, torus.sag(x, y), rtol=0, atol=1e-15)
    # the normal is perpendicular to the surface's tangents (finite differences of the sag)
    nx, ny, nz = torus.normal((x, y, z))
    h = 1e-7
    for dx, dy in ((h, 0.0), (0.0, h)):
        tangent = (dx, dy, torus.sag(x + dx, y + dy) - torus.sag(x - dx, y - dy))
        along = (nx * 2 * tangent[0] + ny * 2 * tangent[1] + nz * tangent[2]) / (2 * h)
        assert np.abs(along).max() < 1e-7


def zmx(surface: str) -> str:
    return (
        "MODE SEQ\nUNIT MM X W X CM MR CPMM\nENPD 4\nFTYP 0 0 1 1 0 0 0\nXFLN 0\nYFLN 0\n"
        "WAVM 1 0.55 1\nPWAV 1\nSURF 0\n  DISZ INFINITY\nSURF 1\n  STOP\n  TYPE TOROIDAL\n"
        f"  CURV 0.495\n{surface}  DISZ 3.8\n  GLAS N-BK7 0 0\nSURF 2\n  DISZ 5\nSURF 3\n"
        "  DISZ 0\n"
    )


def test_a_toroidal_file_reads_its_rotation_radius_and_coefficients_and_writes_them_back():
    text = zmx('  PARM 0 0\n  PARM 1 0\n  PARM 2 1E-3\n  XDAT 1 0 0 0 1 0 0 ""\n')
    shape = parse_zmx(text, "cylinder.zmx").surfaces[0].shape
    assert shape == Toroid(495.0, 0.0, (1e-3 * 1e-3**-1,), math.inf)
    again = parse_zmx(format_zmx(parse_zmx(text, "a.zmx")), "b.zmx").surfaces[0].shape
    assert again.curvature == pytest.approx(shape.curvature, rel=1e-15)
    assert again.aspheric == pytest.approx(shape.aspheric, rel=1e-15)
    assert again.rotation_radius == math.inf
    toroid = parse_zmx(zmx("  PARM 1 25\n"), "t.zmx").surfaces[0].shape
    assert toroid.rotation_radius == pytest.approx(0.025)


def test_zernike_terms_on_a_toroid_are_refused():
    with pytest.raises(InputError, match=r"XDAT 1 3 .*Zernike terms on a toroidal surface"):
        parse_zmx(zmx('  XDAT 1 3 0 0 1 0 0 ""\n'), "z.zmx")
