"""The argument types and option groups that several ``tiwfs`` commands share."""

import argparse

import pytest

from tiwfs.analysis.cli.options import (
    UNWRAP_CHOICES,
    length,
    parse_zernike,
    term_count,
    terms_option,
    zernike_term,
)
from tiwfs.optics.retrieval import options as retrieval_options
from tiwfs.optics.retrieval import unwrap


def test_unwrap_choices_are_the_librarys_own_list():
    # One source: the parser offers exactly what the retriever and the unwrapper accept.
    assert UNWRAP_CHOICES is retrieval_options.UNWRAP_METHODS is unwrap.METHODS


@pytest.mark.parametrize(
    ("text", "metres"),
    [("632.8e-9", 632.8e-9), ("632.8 nm", 632.8e-9), ("1.5 um", 1.5e-6), ("2 mm", 2e-3)],
)
def test_length_reads_metres_or_a_number_with_its_unit(text, metres):
    assert length(text) == pytest.approx(metres, rel=1e-12)


@pytest.mark.parametrize("text", ["red", "5 kg", "nm"])
def test_length_rejects_what_is_not_a_length(text):
    with pytest.raises(argparse.ArgumentTypeError, match=repr(text)):
        length(text)


def test_term_count_accepts_one_or_more():
    assert term_count("1") == 1
    assert term_count("37") == 37


@pytest.mark.parametrize(
    ("text", "message"),
    [("0", "must be >= 1, got 0"), ("-3", "must be >= 1, got -3"), ("4.5", "'4.5'")],
)
def test_term_count_names_the_value_and_the_limit(text, message):
    with pytest.raises(argparse.ArgumentTypeError, match=message):
        term_count(text)


def test_terms_option_defaults_to_eleven_terms():
    parser = argparse.ArgumentParser()
    terms_option(parser)
    assert parser.parse_args([]).terms == 11
    assert parser.parse_args(["--terms", "4"]).terms == 4


@pytest.mark.parametrize(("unit", "scale"), [("m", 1.0), ("nm", 1e-9), ("waves", 632.8e-9)])
def test_parse_zernike_converts_to_metres(unit, scale):
    terms = parse_zernike([zernike_term("4=0.5"), zernike_term("11=-2")], unit, 632.8e-9)
    assert terms == {4: pytest.approx(0.5 * scale), 11: pytest.approx(-2 * scale)}


@pytest.mark.parametrize("text", ["4:0.1", "4=nan", "4=inf", "0=1", "x=1"])
def test_zernike_term_names_the_bad_term(text):
    with pytest.raises(argparse.ArgumentTypeError, match=repr(text)):
        zernike_term(text)


@pytest.mark.parametrize(
    ("argv", "expected"),
    [
        (["--wavelength", "-6.328e-7"], "'-6.328e-7' is -6.328e-07 m, outside"),
        (["--wavelength", "632.8"], "give the unit, e.g. '632.8 nm'"),
        (
            ["--pixel-pitch", "2 mm"],
            "'2 mm' is 0.002 m, outside the plausible range (0 m, 0.001 m]",
        ),
        (["--baseline", "-1e0"], "argument --baseline: '-1e0' is -1 m"),
    ],
)
def test_implausible_lengths_name_the_option_value_and_limit(argv, expected, capsys):
    """Negative numbers in scientific notation reach the validation (not argparse's 'expected
    one argument'), and a wavelength in nanometres without its unit is refused: 632.8 m is
    outside 100 nm to 30 um. The error is one message, not the usage dump."""
    from tiwfs.analysis.cli import main

    with pytest.raises(SystemExit) as stop:
        main(["retrieve", "frame.fits", *argv])
    assert stop.value.code == 2
    error = capsys.readouterr().err
    assert expected in error and f"argument {argv[0]}" in error
    assert "usage:" not in error and "expected one argument" not in error


def test_length_options_take_units():
    """'632.8 nm', '50 cm', '13 um' are converted to metres (astropy's units)."""
    from tiwfs.analysis.cli import build_parser

    args = build_parser().parse_args(
        [
            "retrieve",
            "f.fits",
            "--wavelength",
            "632.8 nm",
            "--pupil-diameter",
            "50 cm",
            "--pixel-pitch",
            "13 um",
            "--segment-gap",
            "4 mm",
            "--baseline",
            "1.5",
        ]
    )
    assert args.wavelength == pytest.approx(632.8e-9, rel=1e-12)
    assert args.pupil_diameter == pytest.approx(0.5, rel=1e-12)
    assert args.pixel_pitch == pytest.approx(13e-6, rel=1e-12)
    assert args.segment_gap == pytest.approx(4e-3, rel=1e-12)
    assert args.baseline == 1.5
