"""TOML input: key lines for messages, unit conversion, one-entry sections."""

import math

import pytest

from tiwfs.optics.io.toml_input import InputError, Section, TomlDocument

TEXT = """\
name = "demo"
angles = ["1 deg", 2, "3 arcmin"]

[detector]
pitch = "5 um"

[[surface]]
radius = "1 m"

[[surface]]
thickness = "2 mm"
radius = 3
"""


def test_line_of_finds_keys_in_their_own_table_only():
    document = TomlDocument(TEXT, "demo.toml")
    assert document.line_of("angles") == 2
    assert document.line_of("pitch") is None  # not at the top level
    assert document.line_of("pitch", "detector") == 5
    assert document.line_of("radius", "surface", 0) == 8
    assert document.line_of("radius", "surface", 1) == 12
    # A key missing from a table points at the table's header.
    assert document.line_of("conic", "surface", 1) == 10
    assert document.line_of("radius", "surface", 2) is None


def test_with_value_reads_one_list_entry_and_names_the_table_in_errors():
    document = TomlDocument(TEXT, "demo.toml")
    top = Section(document, document.data)
    angles = [top.with_value("angles", a).angle("angles") for a in top.raw("angles")]
    assert angles == pytest.approx([math.radians(1), math.radians(2), math.radians(3 / 60)])
    surface = Section(document, document.data["surface"][1], "surface", 1)
    assert surface.with_value("thickness", "7 cm").length("thickness") == pytest.approx(0.07)
    with pytest.raises(InputError, match=r"demo.toml, line 11: surface\[2\].thickness = '7 s'"):
        surface.with_value("thickness", "7 s").length("thickness")
    # The entry's section is its own: reading it marks nothing as used in the table.
    assert surface.used == set()


def test_numbers_exclude_booleans():
    document = TomlDocument("flag = true\ncount = 3\n")
    top = Section(document, document.data)
    assert top.number("count", minimum=1) == 3.0
    with pytest.raises(InputError, match="flag = True: expected a number"):
        top.number("flag")
    with pytest.raises(InputError, match="expected a string such as"):
        top.length("flag")


def test_readers_refuse_what_no_instrument_means():
    """Issue 17: lengths carry units and stay finite and below a million km; counts are whole;
    names are strings; inf only where asked for (a plane's radius)."""
    document = TomlDocument(
        'bare = 632.8\nzero = 0\nflat = "inf"\nfar = "1e300 m"\nhalf = 2.5\nname = nan\n',
        "in.toml",
    )
    top = Section(document, document.data)
    with pytest.raises(InputError, match=r"line 1: bare = 632.8: a value in m needs its unit"):
        top.length("bare")
    assert top.length("zero") == 0.0
    assert top.length("flat", infinite=True) == math.inf
    with pytest.raises(InputError, match="flat = 'inf': must be a finite number"):
        top.length("flat")
    with pytest.raises(InputError, match=r"far = '1e300 m': must be <= 1e\+09 m"):
        top.length("far")
    with pytest.raises(InputError, match="half = 2.5: expected a whole number"):
        top.integer("half")
    with pytest.raises(InputError, match="name = nan: expected a string in quotes"):
        top.text("name")
    assert top.integer("absent", 3) == 3
