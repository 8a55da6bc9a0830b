"""``tiwfs simulate`` and ``retrieve``, run in-process on small frames (256 x 256, 40-px pupil).

The other commands have a test module each beside this one (test_paper.py, test_trace.py, ...).
"""

import json
import math

import numpy as np
import pytest
from astropy.io import fits
from cli_helpers import fails, rejected_by_argparse

from tiwfs.analysis.cli import main
from tiwfs.optics.io.fits_io import read_frame, read_wfe, write_wfe
from tiwfs.optics.pupil.zernike import synthesize

WAVELENGTH = 632.8e-9
SMALL = ["--n", "256", "--pupil-samples", "40"]  # pupil pixel 12.5 mm; B + R + r fits
PUPIL_PIXEL = 0.5 / 40
SUMMARY_KEYS = {
    "frame", "method", "requested_method", "fell_back", "unwrap", "wavelength_m",
    "pupil_pixel_m", "map_shape", "pupil_pixels", "ptv_m", "rms_m", "ptv_waves", "rms_waves",
    "apodization",
}  # fmt: skip


def simulate(path, *options):
    assert main(["simulate", "--out", str(path), *SMALL, *options]) == 0
    return path


def retrieve_json(capsys, path, *options):
    capsys.readouterr()
    assert main(["retrieve", str(path), "--json", *options]) == 0
    return json.loads(capsys.readouterr().out)


@pytest.fixture(scope="module")
def defocus(tmp_path_factory):
    """A frame of 0.05 waves RMS of defocus (Noll 4), default geometry."""
    path = tmp_path_factory.mktemp("cli") / "defocus.fits"
    return simulate(path, "--zernike", "4=0.05")


# --- simulate / retrieve round trips ------------------------------------------------------


def test_simulate_writes_a_readable_frame(defocus, capsys):
    frame = read_frame(defocus)
    assert frame.data.shape == (256, 256)
    assert frame.wavelength == pytest.approx(WAVELENGTH)
    assert frame.focal_length == pytest.approx(5.0)
    assert frame.sampling.pupil_pixel == pytest.approx(PUPIL_PIXEL, rel=1e-9)
    assert frame.geometry.pupil_radius == pytest.approx(0.25)
    assert frame.geometry.reference_radius == pytest.approx(0.025)
    assert frame.geometry.baseline == pytest.approx(1.0)
    assert frame.crpix == (129.0, 129.0)


def test_retrieve_json_round_trip(defocus, capsys):
    summary = retrieve_json(capsys, defocus)
    assert set(summary) == SUMMARY_KEYS
    assert summary["method"] == "plain"
    assert summary["unwrap"] == "none"  # 0.05 waves RMS never wraps
    assert summary["wavelength_m"] == pytest.approx(WAVELENGTH)
    assert summary["pupil_pixel_m"] == pytest.approx(PUPIL_PIXEL, rel=1e-9)
    # A disk of radius 20 pixels.
    assert summary["pupil_pixels"] == pytest.approx(math.pi * 20**2, rel=0.02)
    assert summary["rms_waves"] == pytest.approx(0.05, rel=0.05)
    assert summary["rms_m"] == pytest.approx(summary["rms_waves"] * WAVELENGTH, rel=1e-12)
    assert summary["ptv_m"] == pytest.approx(summary["ptv_waves"] * WAVELENGTH, rel=1e-12)
    # Z4 has PTV 2 sqrt(3) times its RMS.
    assert summary["ptv_waves"] == pytest.approx(2 * math.sqrt(3) * 0.05, rel=0.10)


def test_retrieve_plain_text_summary(defocus, capsys):
    capsys.readouterr()
    assert main(["retrieve", str(defocus)]) == 0
    out = capsys.readouterr().out
    assert str(defocus) in out and "RMS" in out and "unwrap: none" in out
    assert "method: plain;" in out and "regularization" not in out


def test_retrieve_text_summary_names_the_method_it_computed(defocus, capsys):
    # Issue 24: `--method deconvolve` printed the plain method's line, so a user could not
    # tell that the deconvolution ran and was kept, nor with which weight.
    capsys.readouterr()
    assert main(["retrieve", str(defocus), "--method", "deconvolve"]) == 0
    out = capsys.readouterr().out
    summary = retrieve_json(capsys, defocus, "--method", "deconvolve")
    assert not summary["fell_back"]
    regularization = f"{summary['regularization']:.3g}"
    # ... and which reference model and kernel made the map (as the JSON's guard says).
    assert summary["guard"]["reference_model"] == "pixel-centre"
    assert summary["guard"]["reference_kernel"] == "header"
    # ... and what made its interior (defocus is smooth there: the disk average's inversion).
    assert summary["guard"]["interior"] == "smooth-phase inversion"
    assert (
        f"method: deconvolve (regularization {regularization}), pixel-centre model, "
        "header reference, interior smooth-phase inversion; " in out
    )


def test_retrieve_out_writes_a_wfe_fits(defocus, tmp_path, capsys):
    out = tmp_path / "wfe.fits"
    summary = retrieve_json(capsys, defocus, "--out", str(out))
    assert summary["wrote"] == str(out)  # the JSON says what it wrote (issue 24)
    assert "wrote" not in retrieve_json(capsys, defocus)
    assert fits.getheader(out)["BUNIT"] == "m"
    wfe_map = read_wfe(out)
    assert list(wfe_map.wfe.shape) == summary["map_shape"]
    assert int(wfe_map.mask.sum()) == summary["pupil_pixels"]
    assert wfe_map.pupil_pixel == pytest.approx(PUPIL_PIXEL, rel=1e-9)
    assert wfe_map.wavelength == pytest.approx(WAVELENGTH)
    assert wfe_map.method == "plain"
    values = wfe_map.wfe[wfe_map.mask]
    assert values.std() == pytest.approx(summary["rms_m"], rel=1e-6)
    assert abs(values.mean()) < 1e-3 * summary["rms_m"]  # piston removed
    # The pupil centre of the map is the origin of its coordinates.
    x, y = wfe_map.coordinates()
    assert np.abs(x).min() < 0.5 * PUPIL_PIXEL and np.abs(y).min() < 0.5 * PUPIL_PIXEL


@pytest.mark.parametrize("unwrap", ["quality", "least-squares", "none"])
def test_retrieve_unwrap_option(defocus, capsys, unwrap):
    summary = retrieve_json(capsys, defocus, "--unwrap", unwrap)
    assert summary["unwrap"] == unwrap
    assert summary["rms_waves"] == pytest.approx(0.05, rel=0.05)


@pytest.mark.parametrize("method", ["plain", "deconvolve"])
def test_retrieve_apodization_option(defocus, capsys, method):
    bare = retrieve_json(capsys, defocus, "--method", method)
    tapered = retrieve_json(capsys, defocus, "--method", method, "--apodization", "0.5")
    # The taper reaches the retriever (the map changes) and, on a frame that holds the whole
    # PSF, only blurs the lobe slightly.
    assert tapered["rms_waves"] != bare["rms_waves"]
    assert tapered["rms_waves"] == pytest.approx(0.05, rel=0.1)


def test_retrieve_rejects_apodization_outside_zero_one(defocus, capsys):
    err = rejected_by_argparse(capsys, ["retrieve", str(defocus), "--apodization", "1.5"])
    assert "argument --apodization: '1.5' is outside [0, 1]" in err


def test_large_defocus_is_unwrapped_by_auto(tmp_path, capsys):
    path = simulate(tmp_path / "big.fits", "--zernike", "4=0.4")  # ~1.4 waves PTV
    summary = retrieve_json(capsys, path)
    assert summary["unwrap"] in ("quality", "least-squares")
    assert summary["rms_waves"] == pytest.approx(0.4, rel=0.05)


def test_zernike_units_agree(tmp_path, capsys):
    in_waves = retrieve_json(capsys, simulate(tmp_path / "w.fits", "--zernike", "4=0.05"))
    in_nm = retrieve_json(
        capsys,
        simulate(tmp_path / "nm.fits", "--zernike", f"4={0.05 * 632.8}", "--zernike-unit", "nm"),
    )
    assert in_nm["rms_m"] == pytest.approx(in_waves["rms_m"], rel=1e-6)


# --- geometry overrides on retrieve ---------------------------------------------------------


def test_override_equal_to_header_changes_nothing(defocus, capsys):
    plain = retrieve_json(capsys, defocus)
    same = retrieve_json(capsys, defocus, "--baseline", "1.0", "--wavelength", str(WAVELENGTH))
    assert same["rms_m"] == pytest.approx(plain["rms_m"], rel=1e-9)


def test_wrong_baseline_override_changes_the_result(defocus, capsys):
    right = retrieve_json(capsys, defocus)
    wrong = retrieve_json(capsys, defocus, "--baseline", "0.9")
    # Read 8 pixels off the lobe: measured 0.071 against 0.048 waves RMS.
    assert wrong["rms_waves"] > 1.4 * right["rms_waves"]


def test_wrong_baseline_angle_override_reaches_the_retrieval(defocus, capsys):
    # Rotated by 90 degrees, the lobe is read where the frame has no fringes: refused (issue 17)
    # instead of the map of noise it once gave.
    retrieve_json(capsys, defocus)
    err = fails(capsys, ["retrieve", str(defocus), "--baseline-angle", "90"])
    assert "no measurable fringes" in err


def test_overlapping_baseline_override_errors(defocus, capsys):
    err = fails(capsys, ["retrieve", str(defocus), "--baseline", "0.5"])
    assert "baseline B = 0.5 m" in err and "overlaps" in err


def test_override_supplies_a_missing_keyword(defocus, tmp_path, capsys):
    """A frame lacking WAVELEN fails alone and is retrieved with --wavelength."""
    with fits.open(defocus) as hdul:
        header = hdul[0].header.copy()
        data = hdul[0].data.copy()
    del header["WAVELEN"]
    path = tmp_path / "no_wavelen.fits"
    fits.PrimaryHDU(data, header=header).writeto(path)
    err = fails(capsys, ["retrieve", str(path)])
    assert "WAVELEN" in err and "missing" in err and str(path) in err
    rescued = retrieve_json(capsys, path, "--wavelength", str(WAVELENGTH))
    assert rescued["rms_m"] == pytest.approx(retrieve_json(capsys, defocus)["rms_m"], rel=1e-9)


def test_fractional_crpix_round_trip(tmp_path, capsys):
    crpix = (128.5, 130.25)
    path = simulate(tmp_path / "axis.fits", "--zernike", "4=0.05", "--crpix", *map(str, crpix))
    frame = read_frame(path)
    assert frame.crpix == crpix
    assert frame.optical_axis == (129.25, 127.5)
    summary = retrieve_json(capsys, path)
    assert summary["rms_waves"] == pytest.approx(0.05, rel=0.05)
    # The optical axis matters: retrieving about the array centre instead gets it wrong.
    centred = retrieve_json(capsys, path, "--crpix", "129", "129")
    assert abs(centred["rms_waves"] - 0.05) > 0.01
    # ... and --crpix on retrieve restores it on a frame whose header lost it.
    with fits.open(path) as hdul:
        header, data = hdul[0].header.copy(), hdul[0].data.copy()
    del header["CRPIX1"], header["CRPIX2"]
    bare = tmp_path / "bare.fits"
    fits.PrimaryHDU(data, header=header).writeto(bare)
    restored = retrieve_json(capsys, bare, "--crpix", *map(str, crpix))
    assert restored["rms_m"] == pytest.approx(summary["rms_m"], rel=1e-9)


# --- --wfe input ------------------------------------------------------------------------------


def test_wfe_file_input_round_trip(defocus, tmp_path, capsys):
    """A WFE map written with write_wfe (twice finer than the simulation grid) feeds simulate."""
    pixel = PUPIL_PIXEL / 2
    size = 81
    coords = (np.arange(size) - 40) * pixel
    x, y = coords[None, :], coords[:, None]
    wfe = synthesize({4: 0.05 * WAVELENGTH}, x, y, 0.25)
    wfe = np.where(x**2 + y**2 <= (0.25 + pixel) ** 2, wfe, np.nan)
    wfe_path = tmp_path / "input_wfe.fits"
    write_wfe(wfe_path, wfe, pixel, (40.0, 40.0), WAVELENGTH, None)

    frame_path = simulate(tmp_path / "from_file.fits", "--wfe", str(wfe_path))
    from_file = read_frame(frame_path)
    from_zernike = read_frame(defocus)
    np.testing.assert_allclose(
        from_file.data, from_zernike.data, rtol=1e-4, atol=1e-6 * from_zernike.data.max()
    )
    summary = retrieve_json(capsys, frame_path)
    assert summary["rms_m"] == pytest.approx(retrieve_json(capsys, defocus)["rms_m"], rel=1e-4)
    assert summary["rms_waves"] == pytest.approx(0.05, rel=0.05)


def test_wfe_file_adds_to_zernike_terms(tmp_path, capsys):
    size = 41
    coords = (np.arange(size) - 20) * PUPIL_PIXEL
    wfe = synthesize({4: 0.03 * WAVELENGTH}, coords[None, :], coords[:, None], 0.25)
    wfe_path = tmp_path / "part.fits"
    write_wfe(wfe_path, wfe, PUPIL_PIXEL, (20.0, 20.0), None, None)
    total = simulate(tmp_path / "sum.fits", "--wfe", str(wfe_path), "--zernike", "4=0.02")
    reference = simulate(tmp_path / "ref.fits", "--zernike", "4=0.05")
    assert retrieve_json(capsys, total)["rms_m"] == pytest.approx(
        retrieve_json(capsys, reference)["rms_m"], rel=1e-4
    )


# --- bad input: exit code 2 and a message naming the problem ---------------------------------


def test_overlapping_lobes_on_simulate(tmp_path, capsys):
    err = fails(
        capsys, ["simulate", "--out", str(tmp_path / "f.fits"), *SMALL, "--baseline", "0.5"]
    )
    assert "3R + r = 0.775 m" in err and "overlaps" in err
    assert not (tmp_path / "f.fits").exists()


def test_allow_overlap_accepts_with_a_warning(tmp_path, capsys):
    simulate(tmp_path / "f.fits", "--baseline", "0.7", "--allow-overlap")
    assert "tiwfs simulate: warning:" in capsys.readouterr().err
    assert main(["retrieve", str(tmp_path / "f.fits"), "--json", "--allow-overlap"]) == 0
    captured = capsys.readouterr()
    assert "tiwfs retrieve: warning:" in captured.err and "overlaps" in captured.err
    assert json.loads(captured.out)["pupil_pixels"] > 0
    fails(capsys, ["retrieve", str(tmp_path / "f.fits")])


def test_overlap_message_names_the_cli_option(tmp_path, capsys):
    err = fails(
        capsys, ["simulate", "--out", str(tmp_path / "f.fits"), *SMALL, "--baseline", "0.5"]
    )
    assert "--allow-overlap" in err


def test_aliasing_array_too_small(tmp_path, capsys):
    err = fails(
        capsys,
        ["simulate", "--out", str(tmp_path / "f.fits"), "--n", "128", "--pupil-samples", "40"],
    )
    assert "alias" in err and "n = 128" in err


def test_frame_with_nan(defocus, tmp_path, capsys):
    with fits.open(defocus) as hdul:
        header, data = hdul[0].header.copy(), hdul[0].data.copy()
    data[10, 20] = np.nan
    path = tmp_path / "nan.fits"
    fits.PrimaryHDU(data, header=header).writeto(path)
    err = fails(capsys, ["retrieve", str(path)])
    assert "non-finite" in err and "[y=10, x=20]" in err


def test_missing_keyword(tmp_path, capsys):
    """A FITS image written with astropy without WAVELEN."""
    header = fits.Header()
    for key, value in (
        ("FOCALLEN", 5.0),
        ("PIXSCALE", 1e-6),
        ("PUPDIAM", 0.5),
        ("REFDIAM", 0.05),
        ("BASELINE", 1.0),
    ):
        header[key] = value
    path = tmp_path / "bare.fits"
    fits.PrimaryHDU(np.ones((256, 256), np.float32), header=header).writeto(path)
    err = fails(capsys, ["retrieve", str(path)])
    assert "required FITS keyword WAVELEN is missing" in err


def test_missing_file(tmp_path, capsys):
    err = fails(capsys, ["retrieve", str(tmp_path / "absent.fits")])
    assert "absent.fits" in err


@pytest.mark.parametrize("term", ["4:0.1", "4=abc", "x=0.1", "4=0.1=2", "4"])
def test_bad_zernike_syntax(tmp_path, capsys, term):
    message = rejected_by_argparse(
        capsys, ["simulate", "--out", str(tmp_path / "f.fits"), *SMALL, "--zernike", term]
    )
    assert "argument --zernike: expected J=VALUE" in message and repr(term) in message
    assert not (tmp_path / "f.fits").exists()


def test_bad_zernike_index(tmp_path, capsys):
    argv = ["simulate", "--out", str(tmp_path / "f.fits"), *SMALL, "--zernike", "0=0.1"]
    assert "argument --zernike: '0=0.1': J must be a Noll index >= 1" in rejected_by_argparse(
        capsys, argv
    )


@pytest.mark.parametrize(
    ("options", "words"),
    [
        (["--n", "255"], "even"),
        (["--reference-diameter", "0.6"], "smaller than"),
    ],
)
def test_bad_simulate_values(tmp_path, capsys, options, words):
    err = fails(capsys, ["simulate", "--out", str(tmp_path / "f.fits"), *SMALL, *options])
    assert words in err


@pytest.mark.parametrize(
    ("options", "words"),
    [
        (["--pupil-samples", "-40"], "argument --pupil-samples: '-40' is outside [3, inf)"),
        (["--pupil-samples", "0"], "argument --pupil-samples: '0' is outside [3, inf)"),
        (["--amplitude-ratio", "0"], "argument --amplitude-ratio: '0' is outside (0, inf)"),
    ],
)
def test_bad_simulate_values_are_refused_by_the_parser(tmp_path, capsys, options, words):
    argv = ["simulate", "--out", str(tmp_path / "f.fits"), *SMALL, *options]
    assert words in rejected_by_argparse(capsys, argv)


def test_simulate_rejects_crpix_outside_the_frame(tmp_path, capsys):
    fails(capsys, ["simulate", "--out", str(tmp_path / "f.fits"), *SMALL, "--crpix", "0", "0"])


def test_retrieve_rejects_crpix_outside_the_frame(defocus, capsys):
    err = fails(capsys, ["retrieve", str(defocus), "--crpix", "0", "0"])
    assert "CRPIX1" in err and "outside" in err


def test_unknown_unwrap_choice_is_an_argparse_error(defocus, capsys):
    with pytest.raises(SystemExit) as excinfo:
        main(["retrieve", str(defocus), "--unwrap", "magic"])
    assert excinfo.value.code == 2
    assert "invalid choice" in capsys.readouterr().err


def test_phase_shifting_cube_round_trip_below_the_plain_baseline_limit(tmp_path, capsys):
    # B = 0.5 m < 3R + r = 0.8 m: refused by the plain method, accepted with phase steps.
    cube = tmp_path / "cube.fits"
    steps = ["0", "1.5708", "3.1416", "4.7124"]
    short = [*SMALL, "--baseline", "0.5", "--zernike", "4=0.05"]
    assert main(["simulate", "--out", str(cube), *short, "--phase-steps", *steps]) == 0
    capsys.readouterr()
    assert main(["retrieve", str(cube), "--method", "phase-shift", "--json"]) == 0
    summary = json.loads(capsys.readouterr().out)
    assert summary["method"] == "phase-shift"
    assert summary["rms_waves"] == pytest.approx(0.05, rel=0.1)
    tapered = retrieve_json(capsys, cube, "--method", "phase-shift", "--apodization", "0.5")
    assert tapered["rms_waves"] == pytest.approx(summary["rms_waves"], rel=0.05)
    solved = retrieve_json(capsys, cube, "--method", "phase-shift-deconvolve")
    assert solved["method"] == "phase-shift-deconvolve"
    # Rim included: the deconvolution removes the r-blur that phase shifting keeps.
    assert solved["rms_waves"] == pytest.approx(0.05, rel=0.02)
    err = fails(capsys, ["simulate", "--out", str(tmp_path / "f.fits"), *short])
    assert "3R + r" in err


def test_plain_retrieval_of_a_cube_names_the_axis_count(tmp_path, capsys):
    cube = tmp_path / "cube.fits"
    steps = ["0", "2.0944", "4.1888"]
    assert main(["simulate", "--out", str(cube), *SMALL, "--phase-steps", *steps]) == 0
    err = fails(capsys, ["retrieve", str(cube)])
    assert "NAXIS" in err


def test_simulate_with_photon_noise_is_seeded_and_retrievable(tmp_path, capsys):
    noisy = ["--zernike", "4=0.05", "--photons", "1e10", "--read-noise", "0"]
    bright = [*noisy, "--full-well", "1e12", "--adc-bits", "24", "--gain", "1000"]
    paths = [tmp_path / f"{k}.fits" for k in range(3)]
    for path, seed in zip(paths, ("1", "1", "2"), strict=True):
        assert main(["simulate", "--out", str(path), *SMALL, *bright, "--seed", seed]) == 0
    first, again, other = (read_frame(path).data for path in paths)
    np.testing.assert_array_equal(first, again)
    assert not np.array_equal(first, other)
    summary = retrieve_json(capsys, paths[0])
    assert summary["rms_waves"] == pytest.approx(0.05, rel=0.15)


def test_saturated_frames_are_flagged_on_simulate_and_retrieve(tmp_path, capsys):
    path = tmp_path / "hot.fits"
    capsys.readouterr()
    assert main(["simulate", "--out", str(path), *SMALL, "--photons", "1e9"]) == 0
    assert "saturated" in capsys.readouterr().err
    assert read_frame(path).extra["NSATUR"] > 0
    assert main(["retrieve", str(path)]) == 0
    assert "saturated" in capsys.readouterr().err
