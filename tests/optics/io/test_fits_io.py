"""Tests of FITS storage of frames, frame cubes and WFE maps."""

import math
import warnings

import numpy as np
import pytest
from astropy.io import fits

from tiwfs.optics.io.fits_io import (
    FitsKeywordError,
    WfeMap,
    read_frame,
    read_frame_cube,
    read_wfe,
    write_frame,
    write_frame_cube,
    write_wfe,
)
from tiwfs.optics.io.frame import Frame
from tiwfs.optics.pupil.apertures import HexSegmentedPupil
from tiwfs.optics.pupil.grid import PupilGrid
from tiwfs.optics.pupil.sampling import Geometry
from tiwfs.optics.pupil.support import PupilSupport

REQUIRED = ("WAVELEN", "FOCALLEN", "PIXSCALE", "PUPDIAM", "REFDIAM", "BASELINE")


def make_frame(n=16, **changes):
    """A small frame with distinct, non-round geometry values."""
    rng = np.random.default_rng(1)
    kwargs = {
        "data": rng.random((n, n)).astype(np.float32),
        "wavelength": 632.8e-9,
        "focal_length": 12.5,
        "pixel_pitch": 7.4e-6,
        "geometry": Geometry(
            pupil_radius=0.05, reference_radius=0.01, baseline=0.21, baseline_angle=0.3
        ),
        "bandwidth": 20e-9,
        "extra": {"OBJECT": "bench", "EXPTIME": 0.25},
    }
    kwargs.update(changes)
    return Frame(**kwargs)


def rewrite_without(path, *keys):
    """Rewrite a FITS file with the given header keywords removed."""
    with fits.open(path) as hdul:
        header = hdul[0].header.copy()
        data = hdul[0].data.copy()
    for key in keys:
        del header[key]
    fits.PrimaryHDU(data, header=header).writeto(path, overwrite=True)


def test_frame_round_trip_values_and_keywords(tmp_path):
    path = tmp_path / "frame.fits"
    frame = make_frame(crpix=(9.0, 8.0))
    write_frame(path, frame)

    header = fits.getheader(path)
    expected = {
        "WAVELEN": 632.8e-9,
        "FOCALLEN": 12.5,
        "PIXSCALE": 7.4e-6,
        "PUPDIAM": 0.1,
        "REFDIAM": 0.02,
        "BASELINE": 0.21,
        "BASEANGL": math.degrees(0.3),
        "CRPIX1": 9.0,
        "CRPIX2": 8.0,
        "BANDWID": 20e-9,
    }
    for key, value in expected.items():
        assert header[key] == pytest.approx(value, rel=1e-14), key
    assert "[m]" in header.comments["WAVELEN"]
    assert "[deg]" in header.comments["BASEANGL"]
    assert header["BITPIX"] == -32
    assert header["OBJECT"] == "bench"

    back = read_frame(path)
    assert back.data.dtype == np.float32
    np.testing.assert_array_equal(back.data, frame.data)
    assert back.wavelength == pytest.approx(frame.wavelength, rel=1e-14)
    assert back.focal_length == pytest.approx(frame.focal_length, rel=1e-14)
    assert back.pixel_pitch == pytest.approx(frame.pixel_pitch, rel=1e-14)
    assert back.bandwidth == pytest.approx(frame.bandwidth, rel=1e-14)
    assert back.crpix == (9.0, 8.0)
    for name in ("pupil_radius", "reference_radius", "baseline", "baseline_angle"):
        assert getattr(back.geometry, name) == pytest.approx(
            getattr(frame.geometry, name), rel=1e-14
        ), name
    assert back.extra == {"OBJECT": "bench", "EXPTIME": 0.25}


def test_float64_is_stored_as_float32_and_integers_stay_integer(tmp_path):
    doubles = make_frame(data=np.linspace(0, 1, 64).reshape(8, 8))
    write_frame(tmp_path / "d.fits", doubles)
    assert fits.getheader(tmp_path / "d.fits")["BITPIX"] == -32
    np.testing.assert_allclose(read_frame(tmp_path / "d.fits").data, doubles.data, rtol=1e-7)

    counts = make_frame(data=np.arange(64, dtype=np.int32).reshape(8, 8))
    write_frame(tmp_path / "i.fits", counts)
    assert fits.getheader(tmp_path / "i.fits")["BITPIX"] == 32
    back = read_frame(tmp_path / "i.fits")
    assert back.data.dtype == np.float64
    np.testing.assert_array_equal(back.data, counts.data)


def test_zero_bandwidth_is_not_written(tmp_path):
    write_frame(tmp_path / "f.fits", make_frame(bandwidth=0.0))
    assert "BANDWID" not in fits.getheader(tmp_path / "f.fits")
    assert read_frame(tmp_path / "f.fits").bandwidth == 0.0


def test_overwrite_is_refused_by_default(tmp_path):
    path = tmp_path / "f.fits"
    write_frame(path, make_frame())
    with pytest.raises(OSError):
        write_frame(path, make_frame())
    write_frame(path, make_frame(), overwrite=True)


def test_default_crpix(tmp_path):
    path = tmp_path / "f.fits"
    write_frame(path, make_frame(n=16))
    assert fits.getheader(path)["CRPIX1"] == 9.0
    rewrite_without(path, "CRPIX1", "CRPIX2", "BASEANGL")
    back = read_frame(path)
    assert back.crpix == (9.0, 9.0)
    assert back.optical_axis == (8.0, 8.0)
    assert back.geometry.baseline_angle == 0.0


def test_fractional_crpix_round_trip(tmp_path):
    path = tmp_path / "f.fits"
    write_frame(path, make_frame(crpix=(9.25, 7.75)))
    back = read_frame(path)
    assert back.crpix == (9.25, 7.75)
    assert back.optical_axis == (6.75, 8.25)


@pytest.mark.parametrize("keyword", REQUIRED)
def test_missing_required_keyword_is_named(tmp_path, keyword):
    path = tmp_path / "f.fits"
    write_frame(path, make_frame())
    rewrite_without(path, keyword)
    with pytest.raises(FitsKeywordError) as info:
        read_frame(path)
    assert keyword in str(info.value)
    assert "f.fits" in str(info.value)
    assert isinstance(info.value, KeyError) and isinstance(info.value, ValueError)


@pytest.mark.parametrize(
    ("keyword", "value"),
    [
        ("WAVELEN", -1e-6),
        ("PIXSCALE", 0.0),
        ("REFDIAM", 0.1),
        ("REFDIAM", 0.2),
        ("CRPIX1", 17.0),
        ("CRPIX2", 0.0),
        ("BANDWID", -1e-9),
    ],
)
def test_inconsistent_value_is_named(tmp_path, keyword, value):
    path = tmp_path / "f.fits"
    write_frame(path, make_frame())
    fits.setval(path, keyword, value=value)
    with pytest.raises(ValueError, match=keyword):
        read_frame(path)


def test_non_square_image_is_refused(tmp_path):
    path = tmp_path / "f.fits"
    write_frame(path, make_frame())
    header = fits.getheader(path)
    fits.PrimaryHDU(np.zeros((8, 6), np.float32), header=header).writeto(path, overwrite=True)
    with pytest.raises(ValueError, match="NAXIS1 = 6 differs from NAXIS2 = 8"):
        read_frame(path)


@pytest.mark.filterwarnings("ignore:File may have been truncated")
def test_data_shorter_than_header_is_refused(tmp_path):
    path = tmp_path / "f.fits"
    write_frame(path, make_frame(n=8))
    raw = bytearray(path.read_bytes())
    # Claim a 64 x 64 image while the file only holds 8 x 8 pixels.
    for key in (b"NAXIS1", b"NAXIS2"):
        start = raw.index(key.ljust(8) + b"=")
        raw[start : start + 30] = (key.ljust(8) + b"= " + b"64".rjust(20))[:30]
    path.write_bytes(bytes(raw))
    assert fits.getheader(path)["NAXIS1"] == 64
    with pytest.raises(ValueError, match="NAXIS1 = 64, NAXIS2 = 64"):
        read_frame(path)


def test_overrides_take_precedence_and_fill_missing_keywords(tmp_path):
    path = tmp_path / "f.fits"
    write_frame(path, make_frame())
    rewrite_without(path, "BASELINE")
    back = read_frame(path, overrides={"PUPDIAM": 0.12, "baseline": 0.3, "CRPIX1": 5.5})
    assert back.geometry.pupil_radius == 0.06
    assert back.geometry.baseline == 0.3
    assert back.crpix[0] == 5.5
    assert back.geometry.reference_radius == pytest.approx(0.01, rel=1e-14)


def test_overrides_are_checked(tmp_path):
    path = tmp_path / "f.fits"
    write_frame(path, make_frame())
    with pytest.raises(ValueError, match="'NAXIS1'"):
        read_frame(path, overrides={"NAXIS1": 4})
    with pytest.raises(ValueError, match="REFDIAM"):
        read_frame(path, overrides={"PUPDIAM": 0.01})


@pytest.mark.parametrize("keyword", ["lower", "TOOLONGKEY", "WAVELEN", "NAXIS1"])
def test_illegal_or_reserved_extra_keyword_is_refused(tmp_path, keyword):
    with pytest.raises(ValueError, match=keyword):
        write_frame(tmp_path / "f.fits", make_frame(extra={keyword: 1}))


# --- the main pupil's support (OBSCUR, NSPIDER, SPIDERW, SEGRINGS, SEGGAP) --------------------


def test_support_round_trip_and_cards(tmp_path):
    path = tmp_path / "f.fits"
    support = PupilSupport(obscuration=0.3, spiders=4, spider_width=0.002)
    write_frame(path, make_frame(support=support))
    header = fits.getheader(path)
    assert (header["OBSCUR"], header["NSPIDER"], header["SPIDERW"]) == (0.3, 4, 0.002)
    assert isinstance(header["NSPIDER"], int)
    assert "SEGRINGS" not in header and "SEGGAP" not in header  # zero: not written
    assert "[m]" in header.comments["SPIDERW"]
    back = read_frame(path)
    assert back.support == support
    assert back.extra == {"OBJECT": "bench", "EXPTIME": 0.25}  # the cards are not extras
    assert back.aperture == support.aperture(0.05)


def test_a_frame_without_support_cards_is_a_clear_disk(tmp_path):
    path = tmp_path / "f.fits"
    write_frame(path, make_frame())
    header = fits.getheader(path)
    assert not {"OBSCUR", "NSPIDER", "SPIDERW", "SEGRINGS", "SEGGAP"} & set(header)
    assert read_frame(path).support == PupilSupport()


def test_support_cards_written_as_plain_keywords_are_read(tmp_path):
    # Files written before the support was a frame field carry the same cards.
    path = tmp_path / "f.fits"
    write_frame(path, make_frame())
    fits.setval(path, "SEGRINGS", value=1)
    fits.setval(path, "SEGGAP", value=0.001)
    back = read_frame(path)
    assert back.support == PupilSupport(segment_rings=1, segment_gap=0.001)
    assert back.aperture == HexSegmentedPupil.inscribed(0.05, 1, gap=0.001)


@pytest.mark.parametrize(
    ("cards", "match"),
    [
        ({"OBSCUR": 1.2}, r"OBSCUR = 1.2 in .*obscuration must lie in \[0, 1\)"),
        ({"NSPIDER": 2.5, "SPIDERW": 0.01}, "FITS keyword NSPIDER = 2.5 in .* whole number"),
        ({"NSPIDER": 3}, "NSPIDER = 3 in .*spider_width must be > 0 m with 3 spiders"),
        ({"SEGRINGS": -1}, "SEGRINGS = -1 in .* whole number from 0 to 30"),
        ({"SEGGAP": "wide"}, "FITS keyword SEGGAP = 'wide' in .* is not a number"),
    ],
)
def test_bad_support_cards_are_named(tmp_path, cards, match):
    path = tmp_path / "f.fits"
    write_frame(path, make_frame())
    for key, value in cards.items():
        fits.setval(path, key, value=value)
    with pytest.raises(ValueError, match=match):
        read_frame(path)


@pytest.mark.parametrize("keyword", ["OBSCUR", "SEGGAP"])
def test_support_cards_are_reserved_in_extra(tmp_path, keyword):
    with pytest.raises(ValueError, match=f"{keyword} is reserved.*frame.support"):
        write_frame(tmp_path / "f.fits", make_frame(extra={keyword: 0.1}))


def test_cube_round_trip(tmp_path):
    path = tmp_path / "cube.fits"
    rng = np.random.default_rng(2)
    frames = [make_frame(data=rng.random((16, 16)).astype(np.float32)) for _ in range(4)]
    steps = [0.0, math.pi / 2, math.pi, 3 * math.pi / 2]
    write_frame_cube(path, frames, steps)

    header = fits.getheader(path)
    assert header["NAXIS"] == 3 and header["NAXIS3"] == 4
    assert header["NSTEPS"] == 4
    assert header["PHSTEP3"] == pytest.approx(math.pi, rel=1e-14)
    assert header["PUPDIAM"] == 0.1

    back, back_steps = read_frame_cube(path)
    np.testing.assert_allclose(back_steps, steps, rtol=1e-14)
    assert len(back) == 4
    for original, frame in zip(frames, back, strict=True):
        assert frame.data.dtype == np.float32
        np.testing.assert_array_equal(frame.data, original.data)
        assert frame.geometry.pupil_radius == 0.05
        assert frame.crpix == original.crpix
        assert frame.extra == original.extra


def test_cube_checks_its_inputs(tmp_path):
    path = tmp_path / "cube.fits"
    frames = [make_frame(), make_frame(wavelength=700e-9)]
    with pytest.raises(ValueError, match=r"frames\[1\]\.wavelength"):
        write_frame_cube(path, frames, [0.0, 1.0])
    with pytest.raises(ValueError, match="phase_steps has 1 values for 2 frames"):
        write_frame_cube(path, [make_frame(), make_frame()], [0.0])
    obscured = make_frame(support=PupilSupport(obscuration=0.1))
    with pytest.raises(ValueError, match=r"frames\[1\]\.support"):
        write_frame_cube(path, [make_frame(), obscured], [0.0, 1.0])


def test_cube_missing_phase_step_is_named(tmp_path):
    path = tmp_path / "cube.fits"
    write_frame_cube(path, [make_frame(), make_frame()], [0.0, 1.0])
    rewrite_without(path, "PHSTEP2")
    with pytest.raises(FitsKeywordError, match="PHSTEP2"):
        read_frame_cube(path)


def make_wfe(n=32):
    """A defocus-like WFE in metres on a disk, NaN outside."""
    y, x = np.indices((n, n)) - (n / 2 - 0.5)
    rho2 = (x**2 + y**2) / (n / 2) ** 2
    return np.where(rho2 <= 1, 50e-9 * (2 * rho2 - 1), np.nan)


def test_wfe_round_trip(tmp_path):
    path = tmp_path / "wfe.fits"
    wfe = make_wfe()
    write_wfe(path, wfe, 3.125e-3, (15.5, 15.25), 632.8e-9, "plain-fft")

    header = fits.getheader(path)
    assert header["BUNIT"] == "m"
    assert header["PUPSCALE"] == 3.125e-3
    assert (header["CRPIX1"], header["CRPIX2"]) == (16.25, 16.5)
    assert header["WAVELEN"] == 632.8e-9
    assert header["METHOD"] == "plain-fft"

    back = read_wfe(path)
    np.testing.assert_array_equal(np.isnan(back.wfe), np.isnan(wfe))
    np.testing.assert_array_equal(back.wfe, wfe)
    np.testing.assert_array_equal(back.mask, np.isfinite(wfe))
    assert back.pupil_pixel == 3.125e-3
    assert back.center == (15.5, 15.25)
    assert back.wavelength == 632.8e-9
    assert back.method == "plain-fft"

    x, y = back.coordinates()
    assert x.shape == (32,) and y.shape == (32,)
    assert x[0] == pytest.approx(-15.25 * 3.125e-3)
    assert y[0] == pytest.approx(-15.5 * 3.125e-3)
    assert np.diff(x) == pytest.approx(np.full(31, 3.125e-3))


def test_wfe_without_wavelength_or_method(tmp_path):
    path = tmp_path / "wfe.fits"
    write_wfe(path, make_wfe(), 1e-3, (16.0, 16.0), None, None)
    back = read_wfe(path)
    assert back.wavelength is None and back.method is None


def test_wfe_missing_pupscale_is_named(tmp_path):
    path = tmp_path / "wfe.fits"
    write_wfe(path, make_wfe(), 1e-3, (16.0, 16.0), 1e-6, "x")
    rewrite_without(path, "PUPSCALE")
    with pytest.raises(FitsKeywordError, match="PUPSCALE"):
        read_wfe(path)


def test_wfe_units(tmp_path):
    path = tmp_path / "wfe.fits"
    wfe = make_wfe()
    write_wfe(path, wfe, 1e-3, (16.0, 16.0), 1e-6, "x")
    fits.setval(path, "BUNIT", value="nm")
    np.testing.assert_allclose(read_wfe(path).wfe, wfe * 1e-9, rtol=1e-15)
    fits.setval(path, "BUNIT", value="waves")
    with pytest.raises(ValueError, match="BUNIT = 'waves'"):
        read_wfe(path)


def test_wfe_writer_checks_its_inputs(tmp_path):
    path = tmp_path / "wfe.fits"
    with pytest.raises(ValueError, match="pupil_pixel"):
        write_wfe(path, make_wfe(), 0.0, (16.0, 16.0), None, None)
    with pytest.raises(ValueError, match=r"center\[1\] = 40"):
        write_wfe(path, make_wfe(), 1e-3, (16.0, 40.0), None, None)
    with pytest.raises(ValueError, match="infinities"):
        write_wfe(path, np.full((4, 4), np.inf), 1e-3, (2.0, 2.0), None, None)


def test_a_wfe_map_resampled_onto_a_pupil_grid():
    # A plane tilt is reproduced exactly by bilinear interpolation, at any grid pixel.
    n, pixel, center = 33, 1e-3, (16.0, 16.0)
    y, x = (np.indices((n, n)) - 16.0) * pixel
    inside = x**2 + y**2 <= (15 * pixel) ** 2
    wfe_map = WfeMap(np.where(inside, 2e-6 * x - 1e-6 * y, np.nan), pixel, center)
    grid = PupilGrid(64, 0.4 * pixel)  # finer, and centred on index 32
    resampled = wfe_map.on_grid(grid)
    gx, gy = grid.mesh()
    well_inside = gx**2 + gy**2 <= (13 * pixel) ** 2
    np.testing.assert_allclose(
        resampled[well_inside], (2e-6 * gx - 1e-6 * gy)[well_inside], rtol=0, atol=1e-18
    )
    assert resampled[32, 32] == 0.0  # the map's centre lands on the grid's origin
    outside = gx**2 + gy**2 > (16 * pixel) ** 2
    assert not resampled[outside].any()  # 0 outside the map's pupil


#: The first bytes of a PNG image (signature, IHDR), then binary data: not ASCII.
PNG = b"\x89PNG\r\n\x1a\n\x00\x00\x00\rIHDR" + bytes(range(256)) * 40


@pytest.mark.parametrize("reader", [read_frame, read_frame_cube, read_wfe])
@pytest.mark.parametrize("content", [b"wavelength = 632.8e-9\n", b"", PNG])
def test_a_file_that_is_not_fits_is_named_as_such(tmp_path, reader, content):
    """A text, empty or image file named .fits: its path and 'not a FITS file', not astropy's
    advice to try ignore_missing_simple=True nor its warnings about the bytes it read."""
    path = tmp_path / "notes.fits"
    path.write_bytes(content)
    with (
        warnings.catch_warnings(),
        pytest.raises(ValueError, match="notes.fits is not a FITS file") as error,
    ):
        warnings.simplefilter("error")  # astropy's "non-ASCII characters" warning fails
        reader(path)
    assert "ignore_missing_simple" not in str(error.value)


def test_a_cube_where_a_frame_is_expected_suggests_phase_shift(tmp_path):
    """NAXIS = 3 for read_frame points to the phase-shift methods, and a frame for
    read_frame_cube to the cube that simulate --phase-steps writes."""
    cube, frame = tmp_path / "cube.fits", tmp_path / "frame.fits"
    write_frame_cube(cube, [make_frame()] * 3, [0.0, 2.0, 4.0])
    write_frame(frame, make_frame())
    with pytest.raises(ValueError, match=r"NAXIS = 3 .* expected 2.*--method phase-shift"):
        read_frame(cube)
    with pytest.raises(ValueError, match=r"NAXIS = 2 .* expected 3.*--phase-steps"):
        read_frame_cube(frame)
