"""Design files: the shipped examples load, and every bad input names the key, value and line."""

import glob
import textwrap

import pytest

from tiwfs.configurations.design_file import load_design, parse_design
from tiwfs.configurations.fizeau import FizeauLayout
from tiwfs.configurations.michelson import MichelsonLayout
from tiwfs.optics.io.toml_input import InputError, TomlDocument
from tiwfs.optics.pupil.support import PupilSupport

FIZEAU = """
layout = "fizeau"
wavelength = "632.8 nm"
baseline = "1 m"
reference_diameter = "50 mm"

[telescope]
diameter = "0.5 m"
focal_length = "5 m"
primary_focal_length = "1.25 m"
back_focus = "0.25 m"
obscuration = 0.25

[delay_line]
stroke = "100 um"

[perturbation]
m2_decenter_y = "20 um"
fold_tilt_x = "1 arcsec"
"""


def parse(text):
    return parse_design(TomlDocument(textwrap.dedent(text), "design.toml"))


@pytest.mark.parametrize("path", sorted(glob.glob("configurations/examples/*.toml")))
def test_shipped_examples_load_and_trace(path):
    layout = load_design(path)
    summary = layout.summary(terms=4, n=32)
    assert summary["main"]["rms_wfe"] / summary["wavelength"] < 1 / 50


def test_units_and_perturbation_are_read_in_si():
    layout = parse(FIZEAU)
    assert isinstance(layout, FizeauLayout)
    assert layout.reference_radius == pytest.approx(0.025)
    assert layout.delay_line.stroke == pytest.approx(100e-6)
    assert layout.perturbation["m2_decenter_y"] == pytest.approx(20e-6)
    assert layout.perturbation["fold_tilt_x"] == pytest.approx(4.84813681e-6, rel=1e-8)
    assert layout.monolithic  # the paper's off-axis extensions unless the file says otherwise
    separate = parse(FIZEAU.replace('layout = "fizeau"', 'layout = "fizeau"\nmonolithic = false'))
    assert not separate.monolithic


def test_explicit_prescription_and_michelson_tables():
    text = FIZEAU.replace(
        'focal_length = "5 m"\nprimary_focal_length = "1.25 m"\n',
        'm1_radius = "-2.5 m"\nm1_conic = -1.0\nm2_radius = "-0.8 m"\nm2_conic = -2.78\n'
        'separation = "0.95 m"\n',
    )
    assert parse(text).telescope.m2_conic == -2.78
    michelson = load_design("configurations/examples/michelson_8m.toml")
    assert isinstance(michelson, MichelsonLayout)
    assert michelson.fiber.dispersion == pytest.approx(20e-6)
    assert michelson.auxiliary.wfe == {4: pytest.approx(50e-9), 8: pytest.approx(50e-9)}


@pytest.mark.parametrize(
    ("old", "new", "message"),
    [
        ('layout = "fizeau"', 'layout = "gregory"', r"line 2: layout = 'gregory': expected one of"),
        ('baseline = "1 m"', 'baseline = "0.5 m"', "baseline 0.5 m must exceed 3R \\+ r"),
        ('baseline = "1 m"', 'baseline = "1 kg"', r"line 4: baseline = '1 kg'.*not convertible"),
        (
            "obscuration = 0.25",
            'obscuration = 0.25\ncolour = "blue"',
            r"line 13: telescope.colour = 'blue': unknown key",
        ),
        ('stroke = "100 um"', 'stroke = "-1 um"', r"delay_line.stroke = '-1 um'.*must be > 0"),
        # A part's constructor error names the key it is about, not the part's first key.
        (
            'stroke = "100 um"',
            'stroke = "100 um"\ngap = "-5 mm"',
            r"line 16: delay_line.gap = '-5 mm': delay line gap must be > 0 m",
        ),
        (
            'stroke = "100 um"',
            'stroke = "100 um"\nstep = "1 mm"',
            r"line 16: delay_line.step = '1 mm': delay line step must be < its stroke",
        ),
        (
            'm2_decenter_y = "20 um"',
            'm3_decenter = "20 um"',
            r"perturbation.m3_decenter.*unknown degree of freedom",
        ),
        ('diameter = "0.5 m"\n', "", "missing required key telescope.diameter"),
        ('back_focus = "0.25 m"', 'back_focus = "9 m"', r"telescope.focal_length.*back_focus 9.0"),
        ('reference_diameter = "50 mm"\n', "", "missing required key reference_diameter"),
        # Issue 24: the key as written, its line and value, not the library's radius.
        (
            'reference_diameter = "50 mm"',
            'reference_diameter = "-50 mm"',
            r"line 5: reference_diameter = '-50 mm': must be > 0 m$",
        ),
        ('baseline = "1 m"', 'baseline = "0 m"', r"line 4: baseline = '0 m': must be > 0 m$"),
        (
            'diameter = "0.5 m"',
            'diameter = "-0.5 m"',
            r"telescope.diameter = '-0.5 m': must be > 0",
        ),
        # A misspelled required key: the close match, with its line.
        (
            'baseline = "1 m"',
            'baseline_m = "1 m"',
            r"missing required key baseline; the file gives baseline_m \(line 4\): did you mean "
            r"baseline\?",
        ),
        (
            'layout = "fizeau"',
            'layuot = "fizeau"',
            r"missing required key layout \(one of .*\); the file gives layuot \(line 2\)",
        ),
        (
            'diameter = "0.5 m"',
            'diametre = "0.5 m"',
            r"missing required key telescope.diameter; the file gives telescope.diametre "
            r"\(line 8\)",
        ),
        (
            'layout = "fizeau"',
            'layout = "fizeau"\nmonolithic = "yes"',
            r"line 3: monolithic.*true or false",
        ),
    ],
)
def test_bad_design_input_is_named(old, new, message):
    assert old in FIZEAU
    with pytest.raises(InputError, match=message):
        parse(FIZEAU.replace(old, new, 1))


def test_the_telescope_support_is_read_into_one_pupil_support():
    assert parse(FIZEAU).telescope.support == PupilSupport(obscuration=0.25)
    eight = load_design("configurations/examples/michelson_8m.toml").telescope.support
    assert eight == PupilSupport(obscuration=0.14, spiders=4, spider_width=0.1)


@pytest.mark.parametrize(
    ("new", "message"),
    [
        ("obscuration = 1.2", r"line 12: telescope.obscuration = 1.2: obscuration must lie in"),
        (
            "obscuration = 0.25\nspiders = 3",
            r"telescope.spider_width = None: spider_width must be > 0 m with 3 spiders",
        ),
    ],
)
def test_a_bad_support_names_its_own_key(new, message):
    with pytest.raises(InputError, match=message):
        parse(FIZEAU.replace("obscuration = 0.25", new))


def test_missing_layout_and_bad_fiber_units():
    with pytest.raises(InputError, match="missing required key layout"):
        parse(FIZEAU.replace('layout = "fizeau"\n', ""))
    text = open("configurations/examples/michelson_0p5m.toml").read()
    with pytest.raises(InputError, match=r"fiber.attenuation = '12 m'.*not convertible"):
        parse(text.replace('attenuation = "12 dB / km"', 'attenuation = "12 m"'))


@pytest.mark.parametrize(
    ("table", "message"),
    [
        ('{ 4 = "50 kg" }', r"line 24: auxiliary_telescope.wfe = '50 kg': the unit kg is not"),
        ('{ 0 = "50 nm" }', r"auxiliary_telescope.wfe = .*Noll index '0' must be an integer >= 1"),
        ('"50 nm"', r"auxiliary_telescope.wfe = '50 nm': expected a table of Noll index"),
    ],
)
def test_bad_noll_terms_name_the_key_and_line(table, message):
    text = open("configurations/examples/michelson_8m.toml").read()
    with pytest.raises(InputError, match=message):
        parse(text.replace('{ 4 = "50 nm", 8 = "50 nm" }', table))


def test_perturbation_units_follow_each_degree_of_freedom():
    text = FIZEAU.replace('fold_tilt_x = "1 arcsec"', 'fold_tilt_x = 0.001\nfocus = "1 mm"')
    perturbation = parse(text).perturbation
    assert perturbation["focus"] == pytest.approx(1e-3)
    # A bare angle is in degrees, as everywhere in tiwfs input files.
    assert perturbation["fold_tilt_x"] == pytest.approx(1.745329e-5, rel=1e-6)
    michelson = open("configurations/examples/michelson_0p5m.toml").read()
    michelson += '\n[perturbation]\naux_defocus = "50 nm"\n'
    assert parse(michelson).perturbation["aux_defocus"] == pytest.approx(50e-9)


def test_segment_pistons_are_read_for_a_segmented_primary_only():
    segmented = FIZEAU.replace("obscuration = 0.25", 'segment_rings = 1\nsegment_gap = "4 mm"')
    layout = parse(segmented + 'segment_piston_2 = "30 nm"\n')
    assert layout.perturbation["segment_piston_2"] == pytest.approx(30e-9)
    with pytest.raises(InputError, match="segment_piston_2.*unknown degree of freedom"):
        parse(FIZEAU + 'segment_piston_2 = "30 nm"\n')
