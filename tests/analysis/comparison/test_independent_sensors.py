"""The comparison without inverse crimes: every row again, its frames drawn independently.

Checked end to end through ``tiwfs compare --frames fine`` on one case: every default row is
there with the fine-frame label (and HCIPy's when it imports), each receives the budget as its
model-frame twin does, and the reconstructors that inverted their own frames exactly (phase
diversity, the deconvolution) lose that exactness: their errors rise above the model path's
on the same noiseless-enough budget, while staying well below the wavefront itself.
"""

import json

import pytest

from tiwfs.analysis.cli import main
from tiwfs.analysis.comparison.harness import default_sensors
from tiwfs.analysis.comparison.hcipy_shack_hartmann import hcipy_available
from tiwfs.analysis.comparison.independent_frames import FINE_LABEL
from tiwfs.analysis.comparison.independent_sensors import independent_sensors


def test_every_default_row_has_an_independent_twin():
    names = [s.name for s in independent_sensors(hcipy=False)]
    assert names == [s.name + FINE_LABEL for s in default_sensors()]


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    rows = {}
    for frames in ("model", "fine"):
        out = tmp_path_factory.mktemp(frames)
        options = ["--cases", "table1-case2", "--photons", "1e10", "--frames", frames]
        assert main(["compare", "--out", str(out), *options]) == 0
        results = json.loads((out / "results.json").read_text())["results"]["measurements"]
        rows[frames] = {row["sensor"]: row for row in results}
    return rows


def test_the_fine_run_has_every_row_and_the_same_photons(runs):
    model, fine = runs["model"], runs["fine"]
    for name, row in model.items():
        twin = fine[name + FINE_LABEL]
        assert twin["photons_received"] == pytest.approx(row["photons_received"], rel=2e-3)
        assert twin["rms_waves"] is not None
    assert any("HCIPy" in name for name in fine) == hcipy_available()


def test_an_exact_inversion_of_its_own_frames_is_no_longer_exact(runs):
    model, fine = runs["model"], runs["fine"]
    # Measured (table1-case2, 1e10 photons): the deconvolution 0.00060 on its own model's
    # frames, 0.00118 on the fine ones (the solve alone 0.00230: the smooth-phase inversion made
    # its interior).
    for name, rise in (("phase diversity", 2.0), ("tiwfs deconvolved", 1.5)):
        assert model[name]["rms_waves"] < 0.002  # its own model's frames: near exact
        assert fine[name + FINE_LABEL]["rms_waves"] > rise * model[name]["rms_waves"]
        assert fine[name + FINE_LABEL]["rms_waves"] < 0.05  # the wavefront is 0.33 waves RMS
