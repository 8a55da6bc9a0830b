"""The ideal (paraxial) lens against its definition: parallel rays meet on the focal plane at
f tan(theta), a point at -2f is imaged at +2f with magnification -1, both with a perfect
wavefront; its power in the first-order data; the .zmx PARAXIAL surface read and written."""

import math

import numpy as np
import pytest

from tiwfs.optics.io.toml_input import InputError
from tiwfs.optics.raytrace import first_order
from tiwfs.optics.raytrace.files.zemax import parse_zmx, read_zmx_text
from tiwfs.optics.raytrace.files.zemax_export import format_zmx
from tiwfs.optics.raytrace.launch import launch
from tiwfs.optics.raytrace.surfaces import IdealLens, Shape
from tiwfs.optics.raytrace.system import OpticalSystem, Surface
from tiwfs.optics.raytrace.wavefront import pupil_map

WAVELENGTH = 550e-9
F = 0.05


def collimated(focal_length=F):
    """An ideal lens (the stop, F/2) with the image on its focal plane."""
    lens = Surface(Shape(), focal_length, stop=True, ideal_lens=IdealLens(focal_length))
    return OpticalSystem((lens, Surface()), abs(focal_length) / 2, (WAVELENGTH,))


@pytest.mark.parametrize("angle", [0.0, 5.0, 20.0])
def test_parallel_rays_meet_on_the_focal_plane_at_f_tan_theta_with_a_perfect_wavefront(angle):
    system = collimated()
    field = (0.0, math.radians(angle))
    x, y = (a.ravel() for a in np.meshgrid(np.linspace(-0.012, 0.012, 9), [-0.012, 0.0, 0.007]))
    rays = launch(system, x, y, field)
    assert np.all(rays.valid)
    np.testing.assert_allclose(rays.position[0], 0.0, atol=1e-15)
    np.testing.assert_allclose(rays.position[1], F * math.tan(field[1]), rtol=0, atol=1e-15)
    wavefront = pupil_map(system, 32, field)
    assert wavefront.rms_to_chief < 1e-9 * WAVELENGTH


def test_its_power_is_in_the_first_order_data():
    assert first_order(collimated()).efl == pytest.approx(F, rel=1e-14)
    assert first_order(collimated(-F)).efl == pytest.approx(-F, rel=1e-14)


def test_a_lens_is_refused_without_a_focal_length():
    with pytest.raises(ValueError, match="focal length must be finite and non-zero"):
        IdealLens(0.0)


def relay_zmx(glass: str = "") -> str:
    """A point 2f before a PARAXIAL lens of focal length f (50 mm), the image 2f after, an
    object height of 3 mm, object-space NA 0.1."""
    return (
        "MODE SEQ\nUNIT MM X W X CM MR CPMM\nOBNA 0.1 0\nFTYP 1 0 2 1 0 0 0\nXFLN 0 0\n"
        "YFLN 0 3\nWAVM 1 0.55 1\nPWAV 1\nSURF 0\n  DISZ 100\nSURF 1\n  STOP\n"
        f"  TYPE PARAXIAL\n  PARM 1 50\n  PARM 2 1\n  DISZ 100\n{glass}SURF 2\n  DISZ 0\n"
    )


def test_a_paraxial_surface_images_a_point_at_2f_to_2f_with_magnification_minus_one():
    read = read_zmx_text(relay_zmx(), "relay.zmx")
    system = read.system
    assert system.surfaces[0].ideal_lens == IdealLens(0.05, -0.1)  # the object is 2f before
    assert any(note.startswith("PARAXIAL: a perfect thin lens") for note in read.notes)
    for field in system.field_angles:
        wavefront = pupil_map(system, 32, field)
        assert wavefront.lost_fraction == 0.0
        assert wavefront.rms_to_chief < 1e-9 * WAVELENGTH
    chief = launch(system, np.zeros(1), np.zeros(1), system.field_angles[1])
    assert chief.position[1][0] == pytest.approx(-3e-3, abs=1e-15)  # magnification -1


def test_a_paraxial_surface_is_written_back_and_refused_on_glass():
    system = read_zmx_text(relay_zmx(), "relay.zmx").system
    again = parse_zmx(format_zmx(system), "again.zmx")
    assert again.surfaces[0].ideal_lens.focal_length == pytest.approx(0.05, rel=1e-15)
    with pytest.raises(InputError, match="a PARAXIAL lens must be a plane in air"):
        parse_zmx(relay_zmx().replace("  DISZ 100\nSURF 2", "  GLAS N-BK7 0 0\n  DISZ 100\nSURF 2"))


def test_an_object_space_telecentric_file_is_refused_naming_it():
    # the stop on the lens's back focal plane puts the entrance pupil at infinity
    text = relay_zmx().replace("  STOP\n", "").replace("  DISZ 100\nSURF 2", "  DISZ 50\nSURF 2")
    text = text.replace("SURF 2\n  DISZ 0\n", "SURF 2\n  STOP\n  DISZ 10\nSURF 3\n  DISZ 0\n")
    with pytest.raises(ValueError, match="object-space telecentric system"):
        parse_zmx(text, "telecentric.zmx")
