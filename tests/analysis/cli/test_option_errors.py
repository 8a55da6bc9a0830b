"""Issue 17: bad command-line input is refused in one line that names the option the user
typed (not a library parameter), the value and the limit, with exit code 2."""

import pytest
from cli_helpers import fails, rejected_by_argparse

from tiwfs.analysis.cli import main, options, simulate
from tiwfs.optics.io import fits_header
from tiwfs.optics.pupil import support
from tiwfs.optics.retrieval import retriever as retrieval

SMALL = ["--n", "128", "--pupil-samples", "24"]


def test_the_parsers_copies_of_library_limits_are_the_librarys():
    # Written out so that tiwfs --help loads no numpy; one source of truth all the same.
    assert (options.MAX_SPIDERS, options.MAX_SEGMENT_RINGS) == (
        support.MAX_SPIDERS,
        support.MAX_SEGMENT_RINGS,
    )
    assert simulate.MIN_PUPIL_SAMPLES == retrieval.MIN_PUPIL_SAMPLES
    assert simulate.MAX_PHASE_STEP == fits_header.MAX_PHASE_STEP


@pytest.mark.parametrize(
    ("given", "message"),
    [
        (["--obscuration", "2"], "argument --obscuration: '2' is outside [0, 1)"),
        (["--obscuration", "nan"], "argument --obscuration: expected a finite number, got 'nan'"),
        (["--photons", "-5"], "argument --photons: '-5' is outside (0, inf)"),
        (["--adc-bits", "0"], "argument --adc-bits: '0' is outside [1, 24]"),
        (["--adc-bits", "2.5"], "argument --adc-bits: expected a whole number, got '2.5'"),
        (["--amplitude-ratio", "-1"], "argument --amplitude-ratio: '-1' is outside (0, inf)"),
        (["--zernike", "4=nan"], "argument --zernike: '4=nan': J must be a Noll index >= 1"),
        (["--phase-steps", "0", "nan", "1"], "argument --phase-steps: expected a finite number"),
        (["--spiders", "2.5"], "argument --spiders: expected a whole number, got '2.5'"),
        (["--spiders", "1e9"], "argument --spiders: expected a whole number, got '1e9'"),
        (["--segments", "31"], "argument --segments: '31' is outside [0, 30]"),
        (["--qe", "1.5"], "argument --qe: '1.5' is outside (0, 1]"),
        (["--seed", "-1"], "argument --seed: '-1' is outside [0, 9223372036854775807]"),
        (["--n", "1e9"], "argument --n: expected a whole number, got '1e9'"),
        (["--n", "100000"], "argument --n: '100000' is outside [2, 8192]"),
        (["--crpix", "nan", "3"], "argument --crpix: expected a finite number, got 'nan'"),
        (["--spectral-samples", "0"], "argument --spectral-samples: '0' is outside [1, 1001]"),
        # A band wider than the wavelength (700 nm around 632.8 nm) is not a narrow band.
        (["--bandwidth", "700 nm"], "argument --bandwidth: 7e-07 must not exceed --wavelength"),
    ],
)
def test_simulate_options_are_checked_by_the_parser(tmp_path, capsys, given, message):
    out = tmp_path / "f.fits"
    err = rejected_by_argparse(capsys, ["simulate", "--out", str(out), *SMALL, *given])
    assert err.startswith(f"tiwfs simulate: error: {message}")
    assert not out.exists()


def test_the_overlap_error_names_the_option_first(tmp_path, capsys):
    argv = ["simulate", "--out", str(tmp_path / "f.fits"), *SMALL, "--baseline", "0.4"]
    err = fails(capsys, argv)
    assert err.index("--allow-overlap") < err.index("allow_overlap=True")


@pytest.mark.parametrize("segments", [[], ["--segments", "1", "--segment-gap", "10 mm"]])
def test_spiders_without_a_width_name_the_spider_width_option(tmp_path, capsys, segments):
    # A vane of no width blocks nothing: there is no sensible default, so the user is told.
    argv = ["simulate", "--out", str(tmp_path / "f.fits"), *SMALL, *segments, "--spiders", "3"]
    assert "--spiders 3 needs --spider-width" in fails(capsys, argv)
    argv += ["--spider-width", "10 mm"]
    assert main(argv) == 0


def test_an_inverted_photon_range_is_refused(tmp_path, capsys):
    argv = ["noise-curve", "--out", str(tmp_path), "--min-photons", "8", "--max-photons", "4"]
    err = rejected_by_argparse(capsys, argv)
    assert "argument --min-photons: 8 must not exceed --max-photons 4" in err
    assert not list(tmp_path.iterdir())


def test_a_glass_catalogue_that_is_not_agf_is_refused_even_unused(tmp_path, capsys):
    text = tmp_path / "glasses.txt"
    text.write_text("NM N-BK7 2 0 1.5168 64.17 0 0\n")
    argv = ["trace", "optics/raytrace/examples/singlet.toml", "--glass-catalogue", str(text)]
    err = rejected_by_argparse(capsys, argv)
    assert f"argument --glass-catalogue: {str(text)!r} is not a Zemax .agf" in err
    missing = str(tmp_path / "absent.agf")
    err = rejected_by_argparse(capsys, [*argv[:2], "--glass-catalogue", missing])
    assert f"{missing!r}: no such file" in err


@pytest.mark.parametrize(
    ("argv", "expected"),
    [
        (["retrieve", "{tmp}/absent.fits"], "frame {tmp}/absent.fits: no such file or directory"),
        (["layout", "{tmp}/absent.toml"], "{tmp}/absent.toml: no such file"),
        (["tolerance", "{tmp}/absent.toml", "--out", "{tmp}/o"], "{tmp}/absent.toml: no such"),
        (["trace", "{tmp}/absent.zmx"], "prescription {tmp}/absent.zmx: no such file"),
        (["simulate", "--out", "{tmp}/f.fits", "--wfe", "{tmp}/w.fits"], "--wfe {tmp}/w.fits: no"),
    ],
)
def test_os_errors_name_the_option_and_the_path(tmp_path, capsys, argv, expected):
    argv = [word.format(tmp=tmp_path) for word in argv]
    err = fails(capsys, argv)
    assert err.startswith(f"tiwfs {argv[0]}: error: {expected.format(tmp=tmp_path)}")
    assert "Errno" not in err and err.count("\n") == 1


@pytest.mark.parametrize(
    ("argv", "expected"),
    [
        (["simulate", *SMALL, "--out", "{tmp}"], "--out: '{tmp}' is a folder: give a file name"),
        (["simulate", "--out", "{tmp}/no/f.fits"], "--out: '{tmp}/no/f.fits': the folder"),
        (["retrieve", "{tmp}/f.fits", "--out", "{tmp}"], "--out: '{tmp}' is a folder"),
        (["examples", "--out", "{tmp}/file"], "--out: '{tmp}/file': '{tmp}/file' is a file, not"),
        (["noise-curve", "--out", "{tmp}/file/x"], "--out: '{tmp}/file/x': '{tmp}/file' is a file"),
        (["paper", "--out", "{tmp}/file"], "--out: '{tmp}/file': '{tmp}/file' is a file"),
        (["phase-shift-study", "--out", "{tmp}/file"], "--out: '{tmp}/file': '{tmp}/file' is"),
        (["tolerance", "s.toml", "--out", "{tmp}/file"], "--out: '{tmp}/file': '{tmp}/file' is"),
        (["trade", "d.toml", "--out", "{tmp}/file"], "--out: '{tmp}/file': '{tmp}/file' is a"),
        (["layout", "d.toml", "--render", "{tmp}"], "--render: '{tmp}' is a folder"),
        (["layout", "d.toml", "--export", "{tmp}/no/x.glb"], "--export: '{tmp}/no/x.glb': the"),
        (["layout", "d.toml", "--export-prescriptions", "{tmp}/file"], "--export-prescriptions"),
        (["trace", "p.toml", "--export-zmx", "{tmp}"], "--export-zmx: '{tmp}' is a folder"),
        (["trace", "p.toml", "--plot", "{tmp}/file/plots"], "--plot: '{tmp}/file/plots': '{tmp}"),
    ],
)
def test_output_paths_are_checked_before_any_work(tmp_path, capsys, argv, expected):
    # A folder given for a file, a missing folder or a file on a folder's path: refused by
    # the parser, before a study or a simulation runs for minutes and then cannot write.
    (tmp_path / "file").write_text("a file, not a folder")
    argv = [word.format(tmp=tmp_path) for word in argv]
    err = rejected_by_argparse(capsys, argv)
    assert err.startswith(f"tiwfs {argv[0]}: error: argument {expected.format(tmp=tmp_path)}")


@pytest.mark.parametrize(
    ("wavelength", "bandwidth", "refused"),
    [("500 nm", "600nm", True), ("1000 nm", "700nm", False)],
)
def test_a_designs_bandwidth_is_checked_against_the_designs_wavelength(
    tmp_path, capsys, wavelength, bandwidth, refused
):
    # With a design the wavelength is the design's, not --wavelength's default (632.8 nm):
    # 600 nm of band on a 500 nm design is refused, 700 nm on a 1 um design is not.
    design = tmp_path / "design.toml"
    text = open("configurations/examples/fizeau_0p5m.toml").read()
    assert 'wavelength = "632.8 nm"' in text
    design.write_text(text.replace('wavelength = "632.8 nm"', f'wavelength = "{wavelength}"', 1))
    frame = tmp_path / "f.fits"
    argv = ["simulate", str(design), "--out", str(frame), "--bandwidth", bandwidth, *SMALL]
    if refused:
        err = fails(capsys, argv)
        assert err.startswith(
            f"tiwfs simulate: error: --bandwidth 6e-07 m must not exceed the wavelength 5e-07 m "
            f"of {design}"
        )
        assert not frame.exists()
    else:
        assert main(argv) == 0
        assert frame.exists()
