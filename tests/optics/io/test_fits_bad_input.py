"""Issue 17, FITS side: cards astropy cannot parse, counts without a cap, wavelengths not in
metres and maps too coarse to retrieve are refused with a message naming the card (or the
sampling), the value and the limit."""

import numpy as np
import pytest
from astropy.io import fits

from tiwfs.optics.io.fits_io import (
    read_frame,
    read_frame_cube,
    read_wfe,
    write_frame_cube,
    write_wfe,
)
from tiwfs.optics.io.toml_input import WAVELENGTHS
from tiwfs.optics.pupil.sampling import Geometry, Sampling
from tiwfs.optics.pupil.support import MAX_SEGMENT_RINGS, MAX_SPIDERS
from tiwfs.optics.retrieval.retriever import MIN_PUPIL_SAMPLES, Retriever

CARDS = {
    "WAVELEN": 6.328e-7,
    "FOCALLEN": 12.5,
    "PIXSCALE": 7.4e-6,
    "PUPDIAM": 0.1,
    "REFDIAM": 0.02,
    "BASELINE": 0.21,
}


def write(path, **cards):
    """A 16 x 16 frame with the required cards, updated by ``cards``."""
    header = fits.Header()
    for key, value in {**CARDS, **cards}.items():
        header[key] = value
    fits.PrimaryHDU(np.ones((16, 16), np.float32), header=header).writeto(path)
    return path


def replace_card(path, keyword, text):
    """Rewrite the 80-character card of ``keyword`` as ``KEYWORD = text``, byte for byte."""
    raw = bytearray(path.read_bytes())
    start = raw.index(keyword.ljust(8).encode())
    raw[start : start + 80] = f"{keyword.ljust(8)}= {text}".ljust(80).encode()
    path.write_bytes(bytes(raw))


@pytest.mark.parametrize("text", ["NAN", "6.328E-07.5", "INF"])
@pytest.mark.parametrize("keyword", ["WAVELEN", "PUPDIAM", "BASELINE"])
def test_an_unparsable_card_is_named_not_astropy_verify_error(tmp_path, keyword, text):
    path = write(tmp_path / "frame.fits")
    replace_card(path, keyword, text)
    with pytest.raises(ValueError, match=f"FITS card {keyword} in .*frame.fits cannot be parsed"):
        read_frame(path)


def test_an_unparsable_card_of_a_wfe_map_is_named(tmp_path):
    path = tmp_path / "wfe.fits"
    write_wfe(path, np.zeros((4, 4)), 0.01, (2.0, 2.0), 6.328e-7, "plain")
    replace_card(path, "PUPSCALE", "1.0E-02.5")
    with pytest.raises(ValueError, match="FITS card PUPSCALE in .*wfe.fits cannot be parsed"):
        read_wfe(path)


@pytest.mark.parametrize("key", ["OBSCUR", "SPIDERW", "SEGGAP", "NSPIDER", "SEGRINGS"])
def test_a_support_card_that_is_a_string_is_not_a_number(tmp_path, key):
    path = write(tmp_path / "frame.fits", **{key: "abc"})
    with pytest.raises(ValueError, match=f"FITS keyword {key} = 'abc' in .* is not a number"):
        read_frame(path)


@pytest.mark.parametrize(
    ("key", "value", "cap"),
    [
        ("NSPIDER", 1e9, MAX_SPIDERS),
        ("NSPIDER", MAX_SPIDERS + 1, MAX_SPIDERS),
        ("NSPIDER", 2.5, MAX_SPIDERS),
        ("SEGRINGS", MAX_SEGMENT_RINGS + 1, MAX_SEGMENT_RINGS),
        ("SEGRINGS", 1.5, MAX_SEGMENT_RINGS),
    ],
)
def test_a_support_count_must_be_whole_and_capped(tmp_path, key, value, cap):
    path = write(tmp_path / "frame.fits", SPIDERW=0.001, **{key: value})
    with pytest.raises(ValueError, match=f"{key} = .* must be a whole number from 0 to {cap}"):
        read_frame(path)


@pytest.mark.parametrize("value", [632.8, 6.328e-4, 99e-9, 31e-6])
def test_a_wavelength_outside_the_bounds_names_the_card_and_the_limit(tmp_path, value):
    path = write(tmp_path / "frame.fits", WAVELEN=value)
    with pytest.raises(ValueError, match=r"WAVELEN = .* m in .*frame.fits lies outside 1e-07 m"):
        read_frame(path)


@pytest.mark.parametrize("value", WAVELENGTHS)
def test_the_wavelength_bounds_themselves_are_read(tmp_path, value):
    assert read_frame(write(tmp_path / "frame.fits", WAVELEN=value)).wavelength == value


def test_the_cli_wavelength_limits_are_the_input_files_bounds():
    from tiwfs.analysis.cli.options import WAVELENGTHS as CLI_WAVELENGTHS

    # The parser checks --wavelength against its own copy (it must not import astropy).
    assert CLI_WAVELENGTHS == WAVELENGTHS


@pytest.mark.parametrize(("samples", "refused"), [(1.0, True), (2.5, True), (3.0, False)])
def test_a_pupil_below_three_otf_pixels_is_refused(samples, refused):
    # First-order sampling: the pupil pixel is lambda F / (n p), so 2R spans 2R n p / (lambda F).
    geometry = Geometry(pupil_radius=0.05, reference_radius=0.01, baseline=0.5)
    pixel = 2 * geometry.pupil_radius / samples
    sampling = Sampling.from_pupil_pixel(128, 6.328e-7, 10.0, pixel)
    if refused:
        with pytest.raises(ValueError, match=f"needs at least {MIN_PUPIL_SAMPLES}"):
            Retriever(geometry, sampling)
    else:
        Retriever(geometry, sampling)


@pytest.mark.parametrize(("bandwidth", "refused"), [(6.328e-7, False), (6.4e-7, True)])
def test_a_band_wider_than_its_wavelength_is_refused(tmp_path, bandwidth, refused):
    # Issue 24: such a frame was retrieved.  Up to the wavelength itself it still reads.
    path = write(tmp_path / "f.fits", BANDWID=bandwidth)
    if not refused:
        assert read_frame(path).bandwidth == bandwidth
        return
    with pytest.raises(
        ValueError, match=r"BANDWID = 6.4e-07 m in .* must not exceed WAVELEN = 6.328e-07 m"
    ):
        read_frame(path)


@pytest.mark.parametrize("step", ["1E30", "-7000.0"])
def test_a_phase_step_beyond_a_thousand_waves_is_refused(tmp_path, step):
    # Issue 24: a cube with PHSTEP2 = 1e30 was retrieved with --method phase-shift.
    path = tmp_path / "cube.fits"
    frame = read_frame(write(tmp_path / "f.fits"))
    write_frame_cube(path, [frame] * 3, [0.0, 2.0, 4.0])
    replace_card(path, "PHSTEP2", step)
    with pytest.raises(ValueError, match=r"PHSTEP2 = .* rad in .* lies outside -6283.19 to 6283"):
        read_frame_cube(path)
    replace_card(path, "PHSTEP2", "6283.0")  # within: read
    assert read_frame_cube(path)[1][1] == 6283.0
