"""TOML prescriptions: units, solves, and an error naming key, value and line for bad input."""

import math
import textwrap

import pytest

from tiwfs.optics.io.toml_input import InputError, TomlDocument
from tiwfs.optics.raytrace.files.prescription import load_prescription, parse_prescription
from tiwfs.optics.raytrace.paraxial import first_order

SINGLET = """
name = "test"
wavelength = "587.6 nm"
entrance_pupil_diameter = "20 mm"
field_angles = ["0 deg", ["0.5 deg", "1 deg"]]

[[surface]]
radius = "51.68 mm"
thickness = "5 mm"
material = "N-BK7"
semi_diameter = "12 mm"
stop = true

[[surface]]
radius = "inf"
thickness = "paraxial focus"

[[surface]]
"""


def parse(text):
    return parse_prescription(TomlDocument(textwrap.dedent(text), "lens.toml"))


def test_units_are_converted_to_si():
    system = parse(SINGLET)
    assert system.entrance_pupil_diameter == pytest.approx(0.02)
    assert system.wavelengths == pytest.approx((587.6e-9,))
    assert system.field_angles[1] == pytest.approx((math.radians(0.5), math.radians(1.0)))
    front = system.surfaces[0]
    assert front.shape.radius == pytest.approx(0.05168)
    assert front.aperture.semi_diameter == pytest.approx(0.012)


def test_paraxial_focus_solve_puts_the_image_at_focus():
    system = parse(SINGLET)
    assert system.surfaces[1].thickness == pytest.approx(first_order(system).image_distance)


def test_shipped_examples_load():
    hubble = load_prescription("optics/raytrace/examples/hubble.toml")
    assert first_order(hubble).efl == pytest.approx(57.6, rel=2e-3)
    singlet = load_prescription("optics/raytrace/examples/singlet.toml")
    assert first_order(singlet).efl == pytest.approx(0.1, rel=1e-3)


def test_aspheric_and_sellmeier_tables():
    text = SINGLET.replace(
        'material = "N-BK7"',
        "material = { sellmeier_b = [1.03961212, 0.231792344, 1.01046945], "
        'sellmeier_c = [0.00600069867, 0.0200179144, 103.560653] }\naspheric = { r4 = "2 m-3" }',
    )
    system = parse(text)
    assert system.surfaces[0].shape.aspheric == (0.0, 2.0)
    assert float(system.surfaces[0].medium.index(587.5618e-9)) == pytest.approx(1.5168, abs=1e-4)


@pytest.mark.parametrize(
    ("old", "new", "message"),
    [
        ('material = "N-BK7"', 'material = "N-FOO"', r"line 10: surface\[1\].material = 'N-FOO'"),
        ('semi_diameter = "12 mm"', 'semi_diameter = "-12 mm"', r"line 11: .*semi_diameter.*>= 0"),
        ("stop = true\n", "", "exactly one surface must be the stop"),
        (
            'thickness = "5 mm"',
            'thickness = "5 kg"',
            r"line 9: .*thickness = '5 kg'.*not convertible",
        ),
        (
            'radius = "51.68 mm"',
            'radius = "51.68 mm"\ncolour = "red"',
            r"line 9: surface\[1\].colour.*unknown key",
        ),
        (
            'entrance_pupil_diameter = "20 mm"',
            'entrance_pupil_diameter = "0 mm"',
            "entrance_pupil_diameter = '0 mm': must be > 0",
        ),
        ('wavelength = "587.6 nm"\n', "", "missing required key wavelength"),
        ("stop = true", 'stop = "yes"', r"surface\[1\].stop = 'yes': expected true or false"),
        (
            'field_angles = ["0 deg", ["0.5 deg", "1 deg"]]',
            'field_angles = ["95 deg"]',
            "below 90 degrees",
        ),
        (
            'radius = "inf"\n',
            'radius = "inf"\nafter = "sideways"\n',
            r"after = 'sideways': expected one of",
        ),
    ],
)
def test_bad_input_names_the_key_value_and_line(old, new, message):
    assert old in SINGLET
    with pytest.raises(InputError, match=message):
        parse(SINGLET.replace(old, new, 1))


def test_angles_without_a_unit_are_degrees_number_or_string():
    text = SINGLET.replace('radius = "inf"\n', 'radius = "inf"\ntilt_x = "2"\ntilt_y = 2\n', 1)
    back = parse(text).surfaces[1]
    assert back.tilt[:2] == pytest.approx((math.radians(2), math.radians(2)))


def test_not_toml_and_missing_file():
    with pytest.raises(InputError, match="not valid TOML"):
        parse("radius = = 3")
    with pytest.raises(InputError, match="no such file"):
        load_prescription("does/not/exist.toml")


def test_focus_solve_only_before_the_image():
    text = SINGLET.replace('thickness = "5 mm"', 'thickness = "paraxial focus"', 1)
    with pytest.raises(InputError, match="only one 'paraxial focus' solve|belongs on the last"):
        parse(text)
