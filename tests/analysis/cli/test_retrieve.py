"""``tiwfs retrieve``: its method choices are the library's, and a single frame below
3R + r is refused by the single-frame methods only with the overlap allowed."""

import json

import numpy as np
import pytest
from cli_helpers import rejected_by_argparse

from tiwfs.analysis.cli import main, options
from tiwfs.analysis.cli.retrieve import METHOD_NAMES
from tiwfs.optics.io.fits_io import read_wfe
from tiwfs.optics.retrieval.options import REGULARIZATION_RULES
from tiwfs.optics.retrieval.retriever import METHODS

SMALL = ["--n", "256", "--pupil-samples", "40"]


def test_the_method_choices_are_the_retrieval_methods():
    assert METHOD_NAMES == tuple(METHODS)
    assert options.REGULARIZATION_RULES == REGULARIZATION_RULES


@pytest.mark.parametrize("value", ["tikhonov", "-1", "nan", "inf"])
def test_a_bad_regularization_is_one_line_naming_the_accepted_values(tmp_path, capsys, value):
    argv = ["retrieve", str(tmp_path / "f.fits"), "--regularization", value]
    err = rejected_by_argparse(capsys, argv)
    expected = (
        "argument --regularization: expected 'auto', 'wiener', 'discrepancy' or a number >= 0, got"
    )
    assert err.startswith(f"tiwfs retrieve: error: {expected} {value!r}\n")


def test_the_regularization_reaches_the_deconvolution_and_its_summary(tmp_path, capsys):
    frame = tmp_path / "f.fits"
    assert main(["simulate", "--out", str(frame), *SMALL, "--zernike", "4=0.05"]) == 0
    weights = {}
    for value in ("discrepancy", "1e-3"):
        capsys.readouterr()
        argv = ["retrieve", str(frame), "--json", "--method", "deconvolve"]
        assert main([*argv, "--regularization", value]) == 0
        summary = json.loads(capsys.readouterr().out)
        # The weight the deconvolution was solved with (the guard's record, whether or not
        # it kept the map); the top level has it only for a kept map.
        weights[value] = summary["guard"]["regularization"]
        assert summary.get("regularization") == (None if summary["fell_back"] else weights[value])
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
        # The overlapped lobe misfits the deconvolution's model: its guard may return the
        # plain map, and says so (method, fell_back).
        summary = json.loads(capsys.readouterr().out)
        assert summary["requested_method"] == method
        assert summary["method"] == ("plain" if summary["fell_back"] else method)


@pytest.mark.parametrize(
    ("settings", "returned", "outcome"),
    [((), "deconvolve", "kept"), (("--regularization", "1e3"), "plain", "fell back")],
)
def test_the_outputs_name_the_method_that_made_the_map(
    tmp_path, capsys, settings, returned, outcome
):
    # A weight a thousand times the kernel's gain shrinks the field to nothing: the guard
    # must fall back, and the JSON and the FITS map must say so, not only a warning.
    frame, wfe = tmp_path / "f.fits", tmp_path / "wfe.fits"
    assert main(["simulate", "--out", str(frame), *SMALL, "--zernike", "4=0.05"]) == 0
    capsys.readouterr()
    argv = ["retrieve", str(frame), "--json", "--method", "deconvolve", "--out", str(wfe)]
    assert main([*argv, *settings]) == 0
    summary = json.loads(capsys.readouterr().out)
    assert summary["method"] == returned and summary["requested_method"] == "deconvolve"
    assert summary["fell_back"] == (outcome == "fell back")
    assert summary["guard"]["outcome"] == outcome and summary["guard"]["reason"]
    # The weight is the map's only where the deconvolution made it; a fallback's plain map
    # had none (the judged solve's is the guard's).
    if outcome == "fell back":
        assert "regularization" not in summary
        assert summary["guard"]["regularization"] == pytest.approx(1e3)
    else:
        assert summary["regularization"] == summary["guard"]["regularization"] > 0
    written = read_wfe(wfe)
    assert (written.method, written.requested_method, written.outcome) == (
        returned,
        "deconvolve",
        outcome,
    )


def test_a_plain_map_records_no_guard(tmp_path, capsys):
    frame, wfe = tmp_path / "f.fits", tmp_path / "wfe.fits"
    assert main(["simulate", "--out", str(frame), *SMALL, "--zernike", "4=0.05"]) == 0
    capsys.readouterr()
    assert main(["retrieve", str(frame), "--json", "--out", str(wfe)]) == 0
    summary = json.loads(capsys.readouterr().out)
    assert summary["method"] == summary["requested_method"] == "plain"
    assert summary["fell_back"] is False and "guard" not in summary
    assert read_wfe(wfe).outcome is None


GREY = ["--n", "512", "--pupil-samples", "96", "--oversample", "8"]


def _retrieve_json(capsys, argv) -> tuple[dict, str]:
    """The deconvolving command's JSON summary and what it printed on stderr."""
    capsys.readouterr()
    assert main(["retrieve", *argv, "--json", "--method", "deconvolve", "--unwrap", "none"]) == 0
    printed = capsys.readouterr()
    return json.loads(printed.out), printed.err


def test_a_baseline_card_one_percent_off_is_fitted_reported_and_named(tmp_path, capsys):
    frame = tmp_path / "f.fits"
    zernike = ["--zernike", "4=0.1", "5=0.15", "7=0.08", "11=0.05"]
    assert main(["simulate", "--out", str(frame), *GREY, *zernike]) == 0
    right, _ = _retrieve_json(capsys, [str(frame), "--out", str(tmp_path / "right.fits")])
    assert right["calibration"]["header_note"] is None
    wrong = [str(frame), "--baseline", "1.01", "--out", str(tmp_path / "wrong.fits")]
    summary, err = _retrieve_json(capsys, wrong)
    fit = summary["calibration"]
    assert fit["nominal_baseline_m"] == pytest.approx(1.01)
    assert fit["baseline_m"] == pytest.approx(1.0, abs=1e-4)  # 1e-4 m: 0.02 pupil pixel
    assert fit["header_note"].count("BASELINE") == 1
    # The warning the command printed names the card too (tiwfs.analysis.cli.main).
    assert "BASELINE" in err
    maps = [read_wfe(tmp_path / name) for name in ("right.fits", "wrong.fits")]
    both = ~np.isnan(maps[0].wfe) & ~np.isnan(maps[1].wfe)
    assert np.std((maps[0].wfe - maps[1].wfe)[both]) < 1e-6 / 300  # lambda = 1 um


def test_a_baseline_card_beyond_the_fits_reach_is_refused_naming_it(tmp_path, capsys):
    # 2 % of B is 3.8 pupil pixels here: the fit ends on its bound and the header's kernel
    # misfits the frame; before, that map was written, 0.12 waves wrong, with a warning.
    frame, out = tmp_path / "f.fits", tmp_path / "wrong.fits"
    assert main(["simulate", "--out", str(frame), *GREY, "--zernike", "4=0.1", "5=0.15"]) == 0
    capsys.readouterr()
    argv = [str(frame), "--baseline", "1.02", "--out", str(out), "--method", "deconvolve"]
    assert main(["retrieve", *argv, "--unwrap", "none"]) != 0
    err = capsys.readouterr().err
    assert "BASELINE / BASEANGL" in err and "baseline 1.02 m" in err
    assert "the fit stopped at baseline" in err
    assert not out.exists()


def test_a_calibration_frame_fits_the_kernel_for_the_frame(tmp_path, capsys):
    flat, frame = tmp_path / "flat.fits", tmp_path / "f.fits"
    assert main(["simulate", "--out", str(flat), *GREY]) == 0
    assert main(["simulate", "--out", str(frame), *GREY, "--zernike", "4=0.1"]) == 0
    # The header's REFDIAM 10 % too large (0.055 m for the simulated 0.05 m).
    argv = [str(frame), "--reference-diameter", "0.055", "--calibration-frame", str(flat)]
    fit = _retrieve_json(capsys, argv)[0]["calibration"]
    assert fit["frame"] == str(flat)
    assert fit["reference_radius_m"] == pytest.approx(0.025, rel=3e-3)
    assert "REFDIAM" in fit["header_note"]
    capsys.readouterr()
    refused = ["retrieve", str(frame), "--calibration-frame", str(flat)]
    assert main(refused) == 2
    assert "--calibration-frame" in capsys.readouterr().err


def _model_record(capsys, frame, wfe) -> tuple[dict, dict]:
    """The deconvolving command's JSON summary and its map's header cards."""
    from astropy.io import fits

    summary, _ = _retrieve_json(capsys, [str(frame), "--out", str(wfe)])
    return summary, dict(fits.getheader(wfe))


def test_our_periodic_frame_records_the_pixel_centre_model(tmp_path, capsys):
    # `tiwfs simulate` draws the pupil on the retrieval's own grid and transforms it
    # periodically: the pixel-centre model with the header's disk is what describes it.
    frame, wfe = tmp_path / "f.fits", tmp_path / "wfe.fits"
    assert main(["simulate", "--out", str(frame), *SMALL, "--zernike", "4=0.05"]) == 0
    summary, header = _model_record(capsys, frame, wfe)
    assert summary["guard"]["reference_model"] == "pixel-centre"
    assert summary["guard"]["reference_kernel"] == "header"
    assert summary["apodization"] == 0.0 and "calibration" not in summary
    assert (header["REFMODEL"], header["REFKERN"], header["TAPER"]) == ("pixel-centre", "header", 0)
    assert "FITBASE" not in header
    # Defocus alone is smooth: the map's interior is the disk average's inversion, and says so.
    assert summary["guard"]["interior"] == header["INTERIOR"] == "smooth-phase inversion"
    assert 0 <= summary["guard"]["interior_unexplained_waves"] < 1e-4
    # --no-interior keeps the solve's own interior, and says that instead.
    solve, _ = _retrieve_json(capsys, [str(frame), "--no-interior"])
    assert solve["guard"]["interior"] == "deconvolved"


def test_a_finite_detector_frame_records_the_band_model_its_fit_and_taper(tmp_path, capsys):
    # HCIPy's matrix transform onto a detector that cuts the PSF's wings: a finite
    # detector, which the band-limited model describes; its reference disk is fitted, the
    # frame tapered, and the map's header says all three, with the fitted values near
    # HCIPy's true B = 1.50 m and 2r = 0.056 m.
    pytest.importorskip("hcipy")
    import hcipy_frames

    from tiwfs.optics.io.fits_io import write_frame
    from tiwfs.optics.io.frame import Frame
    from tiwfs.optics.pupil.sampling import Geometry

    setup = hcipy_frames.scaled_setup(0.45, 0.028, 1.50, 0.9e-6, 1.08, terms={6: 0.08, 10: 0.04})
    axis = setup.optical_axis
    frame, wfe = tmp_path / "hcipy.fits", tmp_path / "wfe.fits"
    write_frame(
        frame,
        Frame(
            hcipy_frames.frame(setup),
            setup.wavelength,
            setup.focal_length,
            setup.pitch,
            Geometry(setup.radius, setup.ref_radius, setup.baseline),
            crpix=(axis[1] + 1, axis[0] + 1),
        ),
    )
    summary, header = _model_record(capsys, frame, wfe)
    assert not summary["fell_back"]
    assert summary["guard"]["reference_model"] == "band-limited"
    assert summary["guard"]["reference_kernel"] == "fitted"
    assert summary["calibration"]["sampling"] == "band"
    assert summary["apodization"] == header["TAPER"] == 0.5
    assert (header["REFMODEL"], header["REFKERN"]) == ("band-limited", "fitted")
    assert header["INTERIOR"] == summary["guard"]["interior"] == "smooth-phase inversion"
    assert header["FITBASE"] == pytest.approx(1.50, abs=2e-4)
    assert header["FITREFD"] == pytest.approx(0.056, rel=3e-3)
    assert header["FITBANGL"] == pytest.approx(0.0, abs=0.01)
    assert header.keys() >= {"FITEDGE"} and all(len(name) <= 8 for name in header)
