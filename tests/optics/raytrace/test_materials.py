"""Glass catalogue: indices and Abbe numbers against the published catalogue values."""

import numpy as np
import pytest

from tiwfs.optics.raytrace.materials import CATALOGUE, ConstantIndex, abbe_number, glass

D_LINE = 587.5618e-9

# Published n_d and v_d (SCHOTT datasheets; Malitson for fused silica and CaF2).
PUBLISHED = {
    "N-BK7": (1.51680, 64.17),
    "N-SF11": (1.78472, 25.68),
    "F2": (1.62004, 36.37),
    "N-LAK9": (1.69100, 54.71),
    "FUSED_SILICA": (1.45846, 67.82),
    "CAF2": (1.43385, 94.99),
}


@pytest.mark.parametrize("name", sorted(PUBLISHED))
def test_index_and_abbe_number_match_the_catalogue(name):
    n_d, v_d = PUBLISHED[name]
    medium = CATALOGUE[name]
    assert float(medium.index(D_LINE)) == pytest.approx(n_d, abs=5e-5)
    assert abbe_number(medium) == pytest.approx(v_d, abs=0.15)


def test_normal_dispersion_index_falls_with_wavelength():
    wavelengths = np.linspace(400e-9, 1000e-9, 7)
    for medium in CATALOGUE.values():
        assert np.all(np.diff(medium.index(wavelengths)) < 0)


def test_names_are_case_insensitive_and_silica_aliases():
    assert glass("n-bk7") is CATALOGUE["N-BK7"]
    assert glass("silica") is CATALOGUE["FUSED_SILICA"]


def test_unknown_glass_names_the_catalogue():
    with pytest.raises(KeyError, match="unknown glass 'N-FOO'.*N-BK7"):
        glass("N-FOO")


def test_constant_index_must_be_positive_and_may_be_below_one():
    assert ConstantIndex(0.9997).index(500e-9) == 0.9997  # a gas relative to air
    for value in (0.0, -1.5):
        with pytest.raises(ValueError, match=f"index must be > 0 .relative to air., got {value}"):
            ConstantIndex(value)
