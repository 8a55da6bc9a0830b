"""Issue 17: every number of a design file is finite, a whole number where a count is meant,
within its physical bounds and written with its unit; each message names the file, the key,
the value and the limit."""

import textwrap

import pytest

from tiwfs.configurations.design_file import load_design, parse_design
from tiwfs.optics.io.toml_input import InputError, TomlDocument

FIZEAU = open("configurations/examples/fizeau_0p5m.toml").read()
INTERMEDIATE = open("configurations/examples/intermediate_0p5m.toml").read()
MICHELSON = open("configurations/examples/michelson_0p5m.toml").read()


def parse(text):
    return parse_design(TomlDocument(textwrap.dedent(text), "design.toml"))


def edited(text, old, new):
    assert old in text, old
    return text.replace(old, new, 1)


@pytest.mark.parametrize(
    ("text", "old", "new", "message"),
    [
        # inf where a count is meant: refused, not an OverflowError.
        (MICHELSON, "reflections = 2", "reflections = inf", "reflections = inf: must be a finite"),
        (FIZEAU, "obscuration = 0.25", "obscuration = 0.25\nspiders = inf", "spiders = inf"),
        (FIZEAU, "obscuration = 0.25", "obscuration = 0.25\nsegment_rings = inf", "rings = inf"),
        # A length far below an atom is a slip whose reciprocal overflows (was OverflowError).
        (FIZEAU, 'primary_focal_length = "1.25 m"', 'primary_focal_length = "1e-300 m"',
         "primary_focal_length = '1e-300 m': must be 0 or at least 1e-12 m in size"),
        # A bare fibre coefficient is SI: 128.5 s/m^2 and 3 dB/m are slips, not fibres.
        (MICHELSON, 'dispersion = "-300 ps / (nm km)"', "dispersion = 128.5",
         "fiber.dispersion = 128.5: must be <= 0.01 s / m2"),
        (MICHELSON, 'attenuation = "12 dB / km"', "attenuation = 3",
         "fiber.attenuation = 3: must be <= 1 dB / m"),
        # F / f1 = 5 m / 1 mm: a secondary magnifying 5000 times is no telescope.
        (FIZEAU, 'primary_focal_length = "1.25 m"', 'primary_focal_length = "1 mm"',
         "magnification.* must be <= 1000"),
        # A count is a whole number: 2.5 spiders is not 2.
        (FIZEAU, "obscuration = 0.25", "obscuration = 0.25\nspiders = 2.5\nspider_width = '1 mm'",
         "telescope.spiders = 2.5: expected a whole number"),
        (FIZEAU, "obscuration = 0.25", "obscuration = 0.25\nspiders = 100000\n"
         "spider_width = '1 mm'", "spiders = 100000: must be <= 64"),
        # A bare length has no unit: 632.8 m or 632.8 nm?
        (FIZEAU, 'wavelength = "632.8 nm"', "wavelength = 632.8",
         "line 4: wavelength = 632.8: a value in m needs its unit"),
        (FIZEAU, 'wavelength = "632.8 nm"', 'wavelength = "632.8"', "needs its unit"),
        # A wavelength lies between 100 nm and 30 um; inf and 1e300 are not wavelengths.
        (FIZEAU, 'wavelength = "632.8 nm"', 'wavelength = "inf m"', "must be a finite number"),
        (FIZEAU, 'wavelength = "632.8 nm"', 'wavelength = "1e300 m"',
         r"must lie in \[1e-07 m, 3e-05 m\]"),
        (FIZEAU, 'wavelength = "632.8 nm"', 'wavelength = "50 nm"',
         r"must lie in \[1e-07 m, 3e-05 m\]"),
        # The delay line: a finite step below the stroke, a setting within +-stroke / 2.
        (FIZEAU, 'step = "1 nm"', 'step = "inf m"', "delay_line.step = 'inf m': must be a finite"),
        (FIZEAU, 'step = "1 nm"', 'step = "1 mm"', "step must be < its stroke 0.0001 m, got 0.001"),
        (FIZEAU, 'stroke = "100 um"', 'stroke = "10 m"',
         "stroke must be < 4 arm_length = 0.4 m"),
        (FIZEAU, 'setting = "0 m"', 'setting = "1 m"',
         "delay_line.setting = '1 m': must be <= 5e-05 m"),
        (MICHELSON, 'stretcher_stroke = "1 mm"', 'stretcher_stroke = "1 mm"\n'
         'stretcher_setting = "-2 mm"', "stretcher_setting = '-2 mm': must be >= -0.0005 m"),
        # Vanes and gaps narrower than the mirror.
        (FIZEAU, "obscuration = 0.25", "obscuration = 0.25\nspiders = 3\nspider_width = '1 m'",
         "telescope.spider_width = '1 m': must be <= 0.5 m"),
        # Transmissions and reflectances are fractions <= 1.
        (MICHELSON, "periscope_lead", "lens_transmission = 1.5\nperiscope_lead",
         "injection.lens_transmission = 1.5: must be <= 1"),
        (INTERMEDIATE, "lens_transmission = 0.995", "lens_transmission = 1.5",
         "telephoto.lens_transmission = 1.5: must be <= 1"),
        (FIZEAU, "reflectivity = 0.97", "reflectivity = 1.2", "reflectivity = 1.2: must be <= 1"),
        # NaN in a Noll table would make C_A and the coupling NaN.
        (MICHELSON, "reflections = 2", "reflections = 2\nwfe = { 4 = nan }",
         r"auxiliary_telescope.wfe = nan: must be a finite number"),
        (MICHELSON, "reflections = 2", "reflections = 2\nwfe = { 4 = '30' }", "needs its unit"),
        (MICHELSON, "beam_ratio = 0.892", "beam_ratio = 1e300",
         r"beam_ratio = 1e\+300: must be <= 10"),
        # A number too large for a float is an error, not an OverflowError.
        (MICHELSON, "reflections = 2", "reflections = 1" + "0" * 30, "must be <= 100"),
    ],
)  # fmt: skip
def test_bad_numbers_are_named_with_their_limit(text, old, new, message):
    with pytest.raises(InputError, match=message) as caught:
        parse(edited(text, old, new))
    assert str(caught.value).startswith("design.toml")
    assert "\n" not in str(caught.value)


def test_zero_and_a_plane_need_no_unit():
    """0 and inf mean the same in every unit: they may be written bare."""
    layout = parse(edited(FIZEAU, 'setting = "0 m"', "setting = 0"))
    assert layout.delay_setting == 0.0


def test_a_file_that_is_not_utf8_names_the_file_and_the_byte(tmp_path):
    path = tmp_path / "latin1.toml"
    path.write_bytes(FIZEAU.replace("RC", "RC \xb5").encode("latin-1"))
    with pytest.raises(InputError, match=r"latin1.toml: not a UTF-8 text file \(byte 0xb5"):
        load_design(path)


def test_a_telephoto_that_cannot_reach_its_focal_length_says_why():
    """Issue 17: not scipy's "f(a) and f(b) must have different signs"."""
    thick = edited(INTERMEDIATE, 'front_thickness = "8 mm"', 'front_thickness = "0.3 m"')
    with pytest.raises(
        ValueError, match="no lens separation gives a telephoto of focal length 5 m"
    ):
        parse(thick).summary(terms=4, n=32)
