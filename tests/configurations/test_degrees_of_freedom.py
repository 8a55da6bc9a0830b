"""Degrees of freedom as data: every layout's registry, its units, and the input rule that
reads a value by its unit (bare angles in degrees, bare lengths in metres)."""

import textwrap

import astropy.units as u
import numpy as np
import pytest
from layout_designs import SCOPE, fizeau

from tiwfs.configurations.degrees_of_freedom import (
    DegreeOfFreedom,
    DegreesOfFreedom,
    segment_pistons,
)
from tiwfs.configurations.design_file import read_dof
from tiwfs.configurations.fizeau import FizeauLayout
from tiwfs.configurations.intermediate import IntermediateLayout
from tiwfs.configurations.michelson import MichelsonLayout
from tiwfs.configurations.telescope import Telescope
from tiwfs.optics.io.toml_input import InputError, Section, TomlDocument
from tiwfs.optics.pupil.apertures import HexSegmentedPupil
from tiwfs.optics.pupil.support import PupilSupport

LAYOUT_CLASSES = (FizeauLayout, IntermediateLayout, MichelsonLayout)

# The names each layout had before the registry (docs/configurations.md, section 3), typed in
# independently of the code.
MAIN = {
    "m2_decenter_x", "m2_decenter_y", "m2_tilt_x", "m2_tilt_y", "m2_despace",
    "m1_radius_error", "m1_conic_error", "m2_radius_error", "m2_conic_error", "focus",
}  # fmt: skip
DELAY = {"delay_error", "fold_tilt_x", "fold_tilt_y"}
OWN = {
    FizeauLayout: {"ref_m2_decenter_x", "ref_m2_decenter_y", "ref_m2_tilt_x", "ref_m2_tilt_y"},
    IntermediateLayout: {
        "periscope_tilt_x", "periscope_tilt_y", "lens_decenter_x", "lens_decenter_y",
        "lens_despace",
    },
    MichelsonLayout: {
        "stretch_error", "injection_offset_x", "injection_offset_y", "aux_defocus",
        "aux_coma", "periscope_tilt_x", "periscope_tilt_y",
    },
}  # fmt: skip


def _section(text):
    document = TomlDocument(textwrap.dedent(text), "study.toml")
    return Section(document, document.data)


@pytest.mark.parametrize("layout_class", LAYOUT_CLASSES)
def test_each_layout_registers_its_documented_degrees_of_freedom(layout_class):
    registry = layout_class.DEGREES_OF_FREEDOM
    delay = DELAY if layout_class is not MichelsonLayout else set()
    assert set(registry) == MAIN | delay | OWN[layout_class]
    for name, dof in registry.items():
        assert dof.name == name and dof.description and dof.element
        # Tilts are angles, conic errors pure numbers, everything else a length.
        expected = u.rad if "tilt" in name else u.m
        expected = u.dimensionless_unscaled if "conic" in name else expected
        assert dof.unit == expected, name
    # The re-pointing compensator steers with two of the layout's own angles.
    assert all(registry[name].unit == u.rad for name in layout_class.POINTING)


def test_a_layout_instance_adds_one_piston_per_segment_of_a_segmented_primary():
    segmented = Telescope.design(
        0.5, 5.0, 1.25, 0.25, support=PupilSupport(segment_rings=2, segment_gap=0.004)
    )
    layout = fizeau(telescope=segmented)
    pistons = set(layout.degrees_of_freedom) - set(FizeauLayout.DEGREES_OF_FREEDOM)
    count = len(HexSegmentedPupil.inscribed(0.25, 2).centres)
    assert segmented.segment_count == count == 19
    assert pistons == {f"segment_piston_{k}" for k in range(count)}
    assert dict(layout.degrees_of_freedom) == dict(FizeauLayout.registry(segmented))
    assert layout.degrees_of_freedom["segment_piston_4"].element == "M1 segment 4"
    assert SCOPE.segment_count == 0 and len(SCOPE.segment_degrees_of_freedom) == 0


def test_registries_keep_their_order_and_refuse_a_repeated_name():
    a = DegreeOfFreedom("a", u.m, "first", "M1")
    b = DegreeOfFreedom("b", u.rad, "second", "M2")
    both = DegreesOfFreedom(a) | DegreesOfFreedom(b)
    assert list(both) == ["a", "b"] and both["b"] is b and len(both) == 2
    assert repr(both) == "DegreesOfFreedom(a, b)"
    with pytest.raises(ValueError, match="degree of freedom 'a' is registered twice"):
        DegreesOfFreedom(both, a)
    with pytest.raises(KeyError):
        both["c"]


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"unit": u.mm}, r"unit of tilt must be astropy's m, rad or dimensionless \(SI\), got"),
        ({"unit": u.deg}, "unit of tilt must be astropy's m, rad or dimensionless"),
        ({"unit": "rad"}, "unit of tilt must be .*, got 'rad'"),
        ({"name": "m2 tilt"}, "name must be a Python identifier, got 'm2 tilt'"),
    ],
)
def test_a_bad_degree_of_freedom_is_named(kwargs, message):
    values = {"name": "tilt", "unit": u.rad, "description": "a tilt", "element": "M2", **kwargs}
    with pytest.raises(ValueError, match=message):
        DegreeOfFreedom(**values)


def test_segment_pistons_are_lengths_and_a_negative_count_is_refused():
    pistons = segment_pistons(7)
    assert list(pistons) == [f"segment_piston_{k}" for k in range(7)]
    assert all(dof.unit == u.m for dof in pistons.values())
    with pytest.raises(ValueError, match="count must be >= 0 segments, got -1"):
        segment_pistons(-1)


def test_values_are_read_by_the_unit_of_their_degree_of_freedom():
    section = _section(
        """
        tilt_bare = 0.5
        tilt_unit = "2 arcsec"
        length_bare = 0.002
        length_unit = "20 um"
        conic = -0.01
        """
    )
    registry = FizeauLayout.DEGREES_OF_FREEDOM
    tilt, length, conic = (registry[k] for k in ("m2_tilt_x", "m2_despace", "m1_conic_error"))
    # A bare angle is in degrees, as everywhere in tiwfs input files.
    assert read_dof(section, "tilt_bare", tilt) == pytest.approx(np.radians(0.5), rel=1e-12)
    assert read_dof(section, "tilt_unit", tilt) == pytest.approx(2 / 206264.806, rel=1e-8)
    # A bare length is refused: 0.002 could be metres or millimetres.
    with pytest.raises(InputError, match=r"length_bare = 0.002: a value in m needs its unit"):
        read_dof(section, "length_bare", length)
    assert read_dof(section, "length_unit", length) == pytest.approx(20e-6)
    assert read_dof(section, "conic", conic) == pytest.approx(-0.01)
