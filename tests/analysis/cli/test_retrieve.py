"""``tiwfs retrieve``: its method choices are the library's, and a single frame below
3R + r is refused by the single-frame methods only with the overlap allowed."""

import json

import pytest
from cli_helpers import rejected_by_argparse

from tiwfs.analysis.cli import main, options
from tiwfs.analysis.cli.retrieve import METHOD_NAMES
from tiwfs.optics.retrieval.options import REGULARIZATION_RULES
from tiwfs.optics.retrieval.retriever import METHODS

SMALL = ["--n", "256", "--pupil-samples", "40"]


def test_the_method_choices_are_the_retrieval_methods():
    assert METHOD_NAMES == tuple(METHODS)
    assert options.REGULARIZATION_RULES == REGULARIZATION_RULES


@pytest.mark.parametrize("value", ["wiener", "-1", "nan", "inf"])
def test_a_bad_regularization_is_one_line_naming_the_accepted_values(tmp_path, capsys, value):
    argv = ["retrieve", str(tmp_path / "f.fits"), "--regularization", value]
    err = rejected_by_argparse(capsys, argv)
    expected = "argument --regularization: expected 'auto', 'discrepancy' or a number >= 0, got"
    assert err.startswith(f"tiwfs retrieve: error: {expected} {value!r}\n")


def test_the_regularization_reaches_the_deconvolution_and_its_summary(tmp_path, capsys):
    frame = tmp_path / "f.fits"
    assert main(["simulate", "--out", str(frame), *SMALL, "--zernike", "4=0.05"]) == 0
    weights = {}
    for value in ("discrepancy", "1e-3"):
        capsys.readouterr()
        argv = ["retrieve", str(frame), "--json", "--method", "deconvolve"]
        assert main([*argv, "--regularization", value]) == 0
        weights[value] = json.loads(capsys.readouterr().out)["regularization"]
    # The noiseless frame: the discrepancy rule keeps its floor; a number is used as given.
    assert weights == {"discrepancy": pytest.approx(1e-10), "1e-3": pytest.approx(1e-3)}


@pytest.mark.filterwarnings("ignore:baseline B = 0.7 m <= 3R \\+ r:UserWarning")
def test_allow_overlap_reaches_both_single_frame_methods(tmp_path, capsys):
    frame = tmp_path / "short.fits"
    short = [*SMALL, "--baseline", "0.7", "--zernike", "4=0.05", "--allow-overlap"]
    assert main(["simulate", "--out", str(frame), *short]) == 0
    for method in ("plain", "deconvolve"):
        capsys.readouterr()
        assert main(["retrieve", str(frame), "--json", "--method", method]) == 2
        assert "3R + r" in capsys.readouterr().err
        argv = ["retrieve", str(frame), "--json", "--method", method, "--allow-overlap"]
        assert main(argv) == 0
        assert json.loads(capsys.readouterr().out)["method"] == method
