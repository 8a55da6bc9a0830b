"""Figures of a traced system: written through their own Agg canvas, pyplot left alone."""

import subprocess
import sys

import numpy as np
from matplotlib.image import imread

from tiwfs.optics.raytrace import plots
from tiwfs.optics.raytrace.files.prescription import load_prescription
from tiwfs.optics.raytrace.wavefront import pupil_map, spot_diagram

HUBBLE = "optics/raytrace/examples/hubble.toml"


def test_import_and_figures_leave_the_backend_and_pyplot_alone(tmp_path):
    # A fresh interpreter whose user chose the svg backend: importing the module and writing a
    # figure must neither switch it nor import pyplot (which would register a figure manager).
    script = f"""
import sys
import matplotlib
matplotlib.use("svg")
from tiwfs.optics.raytrace import plots
from tiwfs.optics.raytrace.files.prescription import load_prescription
from tiwfs.optics.raytrace.wavefront import spot_diagram
plots.spot_figure(spot_diagram(load_prescription({HUBBLE!r})), {str(tmp_path / "s.png")!r})
print(matplotlib.rcParams["backend"], "matplotlib.pyplot" in sys.modules)
"""
    result = subprocess.run(
        [sys.executable, "-c", script], capture_output=True, text=True, check=True
    )
    assert result.stdout.split() == ["svg", "False"]


def test_figures_are_pngs_of_the_requested_size_with_content(tmp_path):
    system = load_prescription(HUBBLE)
    field = system.field_angles[-1]
    written = {
        "layout": plots.layout_figure(system, tmp_path / "layout.png"),
        "spot": plots.spot_figure(spot_diagram(system, field), tmp_path / "spot.png"),
        "opd": plots.opd_figure(pupil_map(system, 32, field), tmp_path / "opd.png"),
    }
    # figsize (inches) times the 120 dpi the module writes at, as (rows, columns).
    expected = {"layout": (480, 1080), "spot": (540, 540), "opd": (504, 600)}
    for name, path in written.items():
        assert path == tmp_path / f"{name}.png"
        image = imread(path)
        assert image.shape[:2] == expected[name]
        # Something is drawn: well over a few per cent of the pixels are not white.
        assert np.mean(image[..., :3].min(axis=-1) < 0.9) > 0.02
