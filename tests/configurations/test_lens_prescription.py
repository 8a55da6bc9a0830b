"""An intermediate design's reference lens given as ``[[telephoto.surface]]`` tables."""

from __future__ import annotations

from pathlib import Path

import pytest

from tiwfs.configurations.design_file import load_design
from tiwfs.optics.io.toml_input import InputError
from tiwfs.optics.raytrace.paraxial import first_order

ROOT = Path(__file__).resolve().parents[2]
DESIGN = (ROOT / "configurations/examples/intermediate_0p5m.toml").read_text()
TELEPHOTO = DESIGN[DESIGN.index("[telephoto]") : DESIGN.index("[delay_line]")]


def with_lens(tmp_path: Path, tables: str) -> Path:
    path = tmp_path / "design.toml"
    path.write_text(DESIGN.replace(TELEPHOTO, "[telephoto]\nperiscope_lead = '0.2 m'\n\n" + tables))
    return path


def lens_tables(r1: str, gap: str, r3: str, back: str) -> str:
    """Two N-BK7 singlets, plano at the back, as four surface tables."""
    rows = [(r1, "8 mm", "N-BK7"), (None, gap, None), (r3, "5 mm", "N-BK7"), (None, back, None)]
    text = ""
    for radius, thickness, material in rows:
        text += "\n[[telephoto.surface]]\n" + (f'radius = "{radius}"\n' if radius else "")
        text += f'thickness = "{thickness}"\n' + (f'material = "{material}"\n' if material else "")
    return text


def test_the_thin_lens_telephoto_written_as_surfaces_traces_the_same_arm(tmp_path):
    # The example's telephoto, solved from its focal lengths, written back surface by surface:
    # the reference arm is the same optics, so its WFE and OPD are the same to rounding.
    thin = load_design(ROOT / "configurations/examples/intermediate_0p5m.toml")
    focal = first_order(thin.arms.main).efl
    s = thin.telephoto.solve(focal, thin.reference_radius * 1.05, thin.wavelength)
    tables = lens_tables(
        f"{s[0].shape.radius!r} m", f"{s[1].thickness!r} m", f"{s[2].shape.radius!r} m",
        f"{s[3].thickness!r} m",
    )  # fmt: skip
    prescribed = load_design(with_lens(tmp_path, tables))
    a = thin.summary(terms=4, n=24)["reference"]
    b = prescribed.summary(terms=4, n=24)["reference"]
    assert b["rms_wfe"] == pytest.approx(a["rms_wfe"], rel=1e-9)
    assert a["rms_wfe"] < 1e-8  # at the design wavelength the lens is near perfect


def test_a_focus_solve_elsewhere_than_the_last_surface_is_refused(tmp_path):
    tables = lens_tables("0.78 m", "paraxial focus", "-0.26 m", "paraxial focus")
    with pytest.raises(InputError, match=r"telephoto\.surface\[2\]\.thickness.*last lens surface"):
        load_design(with_lens(tmp_path, tables))


def test_a_mirror_in_the_lens_is_refused(tmp_path):
    tables = lens_tables("0.78 m", "1 m", "-0.26 m", "paraxial focus").replace(
        'material = "N-BK7"', 'material = "mirror"', 1
    )
    with pytest.raises(InputError, match="refracting surfaces only"):
        load_design(with_lens(tmp_path, tables))
