"""Issue 17, retrieval side: frames without fringes are refused, clipped frames are flagged from
their data, NSATUR must be a count, and ``--out`` never replaces an input."""

import numpy as np
import pytest
from astropy.io import fits

from tiwfs.analysis.cli import main
from tiwfs.optics.io.atomic_files import replace_atomically
from tiwfs.optics.io.frame import PLATEAU_PIXELS, clipped_pixels

SMALL = ["--n", "256", "--pupil-samples", "40", "--zernike", "4=0.05"]


def simulate(path, *options):
    assert main(["simulate", "--out", str(path), *SMALL, *options]) == 0
    return path


def rewrite(path, data=None, **cards):
    """Rewrite a frame with new data and/or cards (None deletes a card)."""
    with fits.open(path) as hdul:
        header, old = hdul[0].header.copy(), hdul[0].data.copy()
    for key, value in cards.items():
        if value is None:
            header.remove(key, ignore_missing=True)
        else:
            header[key] = value
    fits.PrimaryHDU(old if data is None else data, header=header).writeto(path, overwrite=True)
    return old


@pytest.mark.parametrize("kind", ["constant", "noise"])
def test_a_frame_without_fringes_is_refused(tmp_path, capsys, kind):
    path = simulate(tmp_path / "f.fits")
    shape = fits.getdata(path).shape
    rng = np.random.default_rng(7)
    data = np.full(shape, 100.0) if kind == "constant" else rng.poisson(100.0, shape) * 1.0
    rewrite(path, data.astype(np.float32))
    capsys.readouterr()
    assert main(["retrieve", str(path)]) == 2
    err = capsys.readouterr().err
    assert "no measurable fringes" in err and len(err.strip().splitlines()) == 1


@pytest.mark.parametrize("photons", ["1e5", "1e7"])
def test_noisy_frames_down_to_the_noise_curves_lowest_count_are_retrieved(tmp_path, photons):
    # docs/noise.md: tiwfs noise-curve starts at 1e5 photons by default.
    path = simulate(tmp_path / "f.fits", "--photons", photons, "--seed", "3")
    assert main(["retrieve", str(path)]) == 0


def test_a_frame_clipped_by_hand_is_flagged_with_its_count(tmp_path, capsys):
    path = simulate(tmp_path / "f.fits")
    data = fits.getdata(path).astype(np.float64)
    level = np.sort(data.ravel())[-37]  # the 37 brightest pixels end on one value
    rewrite(path, np.minimum(data, level).astype(np.float32), NSATUR=None)
    capsys.readouterr()
    assert main(["retrieve", str(path)]) == 0
    err = capsys.readouterr().err
    assert "37 saturated pixel(s) (a flat-topped peak in the data)" in err


def test_an_unclipped_frame_is_not_flagged(tmp_path, capsys):
    path = simulate(tmp_path / "f.fits")
    capsys.readouterr()
    assert main(["retrieve", str(path)]) == 0
    assert "saturated" not in capsys.readouterr().err


def test_a_plateau_needs_more_than_a_symmetric_peaks_four_pixels():
    y, x = np.mgrid[0:16, 0:16] - 7.5  # a Gaussian centred on a pixel corner: 4 equal maxima
    peak = np.exp(-(x**2 + y**2) / 8)
    assert (peak == peak.max()).sum() == 4 < PLATEAU_PIXELS
    assert clipped_pixels(peak) == 0
    # Clipped at the level of its 5th brightest value: the analytic count of pixels above it.
    level = np.exp(-(1.5**2 + 0.5**2) / 8)
    assert clipped_pixels(np.minimum(peak, level)) == int((peak >= level - 1e-12).sum()) == 12


@pytest.mark.parametrize("value", ["abc", 2.5, -1])
def test_nsatur_must_be_a_count(tmp_path, capsys, value):
    path = simulate(tmp_path / "f.fits")
    rewrite(path, NSATUR=value)
    capsys.readouterr()
    assert main(["retrieve", str(path)]) == 2
    err = capsys.readouterr().err
    assert f"FITS keyword NSATUR = {value!r} in {path}" in err


def test_out_equal_to_the_input_frame_is_refused_and_the_frame_kept(tmp_path, capsys):
    path = simulate(tmp_path / "f.fits")
    before = path.read_bytes()
    assert main(["retrieve", str(path), "--out", str(tmp_path / "." / "f.fits")]) == 2
    assert "is the frame input" in capsys.readouterr().err
    assert path.read_bytes() == before


def test_simulate_out_equal_to_its_wfe_input_is_refused(tmp_path, capsys):
    frame = simulate(tmp_path / "f.fits")
    wfe = tmp_path / "w.fits"
    assert main(["retrieve", str(frame), "--out", str(wfe)]) == 0
    before = wfe.read_bytes()
    assert main(["simulate", "--out", str(wfe), *SMALL, "--wfe", str(wfe)]) == 2
    assert "is the wfe input" in capsys.readouterr().err
    assert wfe.read_bytes() == before


def test_a_failed_write_leaves_the_old_file_and_no_temporary(tmp_path):
    path = tmp_path / "wfe.fits"
    path.write_bytes(b"old")

    def fail(temporary):
        temporary.write_bytes(b"half")
        raise OSError("disk full")

    with pytest.raises(OSError, match="disk full"):
        replace_atomically(path, fail)
    assert path.read_bytes() == b"old" and [p.name for p in tmp_path.iterdir()] == ["wfe.fits"]
