"""Zemax .agf catalogues: each dispersion formula against its law, refused formulas named."""

import pytest

from tiwfs.optics.raytrace.files.agf import AgfGlass, read_agf, read_zemax_text
from tiwfs.optics.raytrace.materials import CATALOGUE

TEST_AGF = "tests/optics/raytrace/zmx/TEST.AGF"
D_LINE = 587.5618e-9


def test_sellmeier_1_glass_gives_the_data_sheet_index():
    catalogue = read_agf(TEST_AGF)
    assert catalogue.name == "TEST"
    n_sk16 = catalogue.glass("n-sk16")
    # SCHOTT data sheet: N-SK16 nd = 1.62041 (5 decimals published).
    assert n_sk16.index(D_LINE) == pytest.approx(1.62041, abs=1e-5)


def test_schott_formula_bk7_gives_the_data_sheet_index():
    # The pre-1992 SCHOTT power series of BK7; the catalogue gives nd = 1.51680.
    glass = read_agf(TEST_AGF).glass("BK7-SCHOTT-FORMULA")
    assert glass.index(D_LINE) == pytest.approx(1.5168, abs=2e-5)
    # ...and agrees with the Sellmeier law of N-BK7 to the catalogue's accuracy over the visible.
    for wavelength in (450e-9, 550e-9, 650e-9):
        assert glass.index(wavelength) == pytest.approx(
            CATALOGUE["N-BK7"].index(wavelength), abs=5e-5
        )


@pytest.mark.parametrize(
    ("formula", "coefficients", "wavelength_um", "expected"),
    [
        # Each term of each law on its own, with n chosen exact: the powers and the order of
        # the CD coefficients are those of the OpticStudio manual.
        (1, (2.0, 0.0, 0.25), 1.0, 1.5),  # n^2 = a0 + a2 / l^2
        (1, (2.0, 0.0, 0.0, 0.0, 0.0, 0.25 * 2.0**8), 2.0, 1.5),  # a5 / l^8
        (2, (0.0, 0.0, 0.0, 0.0, 1.25, 0.0), 1.0, 1.5),  # K3 l^2 / (l^2 - L3)
        (2, (0.625, 0.5, 0.0, 0.0, 0.0, 0.0), 1.0, 1.5),  # K1 l^2 / (l^2 - L1), L1 = 0.5
        (3, (1.6,), 0.7, 1.6),
        (3, (1.0, 0.0, 0.0, 0.5), 1.0, 1.5),  # D l^2
        (5, (1.0, 1.0), 2.0, 1.5),  # n0 + A / l
        (5, (1.0, 0.0, 0.5 * 2.0**3.5), 2.0, 1.5),  # B / l^3.5
        (6, (0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.25, 0.0), 1.0, 1.5),  # 4th Sellmeier term
        (7, (2.0, 0.25, 0.0), 1.0, 1.5),  # B / (l^2 - C)
        (7, (2.5, 0.0, 0.0, 0.25), 1.0, 1.5),  # - D l^2
        (8, (2.0, 0.125, 0.5), 1.0, 1.5),  # B l^2 / (l^2 - C)
        (9, (2.0, 0.0, 0.0, 0.125, 0.5), 1.0, 1.5),  # D l^2 / (l^2 - E)
        (10, (2.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.25 * 2.0**12), 2.0, 1.5),  # a7 / l^12
        (12, (2.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.25 / 16.0), 2.0, 1.5),  # a6 l^4
        (11, (0.0,) * 8 + (1.25, 0.0), 1.0, 1.5),  # 5th Sellmeier term
    ],
)
def test_each_formula_follows_its_law(formula, coefficients, wavelength_um, expected):
    glass = AgfGlass("G", formula, coefficients)
    assert glass.index(wavelength_um * 1e-6) == pytest.approx(expected, rel=1e-14)


def test_an_unsupported_formula_is_named_when_the_glass_is_used():
    catalogue = read_agf(TEST_AGF)  # the catalogue itself loads
    with pytest.raises(ValueError, match=r"OLD-SELLMEIER2.*formula 4 \(Sellmeier 2\)"):
        catalogue.glass("OLD-SELLMEIER2")
    with pytest.raises(KeyError, match="no glass 'N-FOO' in catalogue TEST"):
        catalogue.glass("N-FOO")


def test_utf16_catalogue_with_a_bom_reads_like_ascii(tmp_path):
    text = read_zemax_text(TEST_AGF)
    path = tmp_path / "WIDE.AGF"
    path.write_bytes(b"\xff\xfe" + text.replace("\n", "\r\n").encode("utf-16-le"))
    assert read_agf(path).records == read_agf(TEST_AGF).records


def test_malformed_catalogue_names_file_and_line(tmp_path):
    path = tmp_path / "BAD.AGF"
    path.write_text("CC bad\nCD 1 2 3\n")
    with pytest.raises(ValueError, match=r"BAD.AGF, line 2: CD line before any NM"):
        read_agf(path)
    path.write_text("NM GLASS 2 0 1.5 50\nCD 1 x 3\n")
    with pytest.raises(ValueError, match=r"line 2: CD coefficients must be numbers"):
        read_agf(path)
