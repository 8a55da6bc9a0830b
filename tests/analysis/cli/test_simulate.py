"""``tiwfs simulate``: the design path, the spectrum, the photon budget and the support cards.

Frames are small (256 x 256, 40 pupil pixels across 2R) so that each command runs in well
under a second.
"""

import json
import math

import numpy as np
import pytest
from astropy.io import fits
from cli_helpers import rejected_by_argparse

from tiwfs.analysis.cli import main
from tiwfs.configurations.design_file import load_design
from tiwfs.optics.io.fits_io import read_frame, read_frame_cube, read_wfe, write_wfe
from tiwfs.optics.propagation.imaging import psf
from tiwfs.optics.propagation.source import collecting_area, photons_per_frame
from tiwfs.optics.pupil.sampling import Geometry
from tiwfs.optics.pupil.support import PupilSupport
from tiwfs.optics.raytrace.paraxial import first_order

FIZEAU = "configurations/examples/fizeau_0p5m.toml"
SMALL = ["--n", "256", "--pupil-samples", "40"]


def simulate(path, *options):
    assert main(["simulate", "--out", str(path), *SMALL, *options]) == 0
    return path


def test_a_design_frame_has_the_design_geometry_focal_length_and_support(tmp_path):
    frame = read_frame(simulate(tmp_path / "f.fits", FIZEAU))
    layout = load_design(FIZEAU)
    arms = layout.arms
    assert frame.geometry.pupil_radius == pytest.approx(arms.geometry.pupil_radius, rel=1e-14)
    assert frame.geometry.baseline == pytest.approx(arms.geometry.baseline, rel=1e-14)
    assert frame.wavelength == pytest.approx(arms.wavelength, rel=1e-14)
    efl = first_order(arms.main, arms.wavelength).efl
    assert frame.focal_length == pytest.approx(efl, rel=1e-14)
    assert frame.support == layout.telescope.support == PupilSupport(obscuration=0.25)
    assert fits.getheader(tmp_path / "f.fits")["OBSCUR"] == 0.25


def test_a_design_cube_moves_the_delay_line_by_each_step(tmp_path):
    path = simulate(tmp_path / "cube.fits", FIZEAU, "--phase-steps", "0", "1.5708")
    (first, moved), steps = read_frame_cube(path)
    np.testing.assert_allclose(steps, [0.0, 1.5708])
    single = read_frame(simulate(tmp_path / "single.fits", FIZEAU))
    np.testing.assert_array_equal(first.data, single.data)
    # Plane 2: the layout with its path actuator moved by 1.5708 rad of the wavelength.
    layout = load_design(FIZEAU)
    name, current, _, _ = layout.actuator()
    wavelength = layout.arms.wavelength
    stepped = layout.with_settings(**{name: current + 1.5708 * wavelength / (2 * math.pi)})
    pixel = 2 * layout.arms.geometry.pupil_radius / 40
    expected = psf(stepped.arms.pupil(256, pixel), first.sampling)
    np.testing.assert_allclose(moved.data, expected, rtol=1e-6, atol=1e-6 * expected.max())
    assert not np.allclose(moved.data, first.data, rtol=0, atol=1e-3 * first.data.max())


def test_a_band_is_recorded_and_needs_two_samples(tmp_path, capsys):
    frame = read_frame(simulate(tmp_path / "band.fits", "--bandwidth", "20e-9"))
    assert frame.bandwidth == 20e-9
    capsys.readouterr()
    argv = ["simulate", "--out", str(tmp_path / "b.fits"), *SMALL, "--bandwidth", "20e-9"]
    assert main([*argv, "--spectral-samples", "1"]) == 2
    assert (
        "spectral samples must be an integer >= 2 across a band, got 1" in capsys.readouterr().err
    )


def test_a_magnitude_gives_the_photons_that_both_arms_collect(tmp_path):
    options = ["--magnitude", "6", "--band", "R", "--exposure", "0.02", "--amplitude-ratio", "0.8"]
    frame = read_frame(simulate(tmp_path / "star.fits", *options, "--filter-width", "0.02"))
    geometry = Geometry(0.25, 0.025, 1.0)
    expected = photons_per_frame(
        6.0, "R", collecting_area(geometry, 0.8), 0.02, bandwidth_fraction=0.02
    )
    assert frame.extra["PHOTONS"] == pytest.approx(expected, rel=1e-12)
    assert (frame.extra["GAIN"], frame.extra["BIAS"], frame.extra["NSATUR"]) == (1.0, 100.0, 0)
    # The ADU total: the QE-scaled photons plus the bias of every pixel.
    assert frame.data.sum() == pytest.approx(0.9 * expected + 100.0 * 256**2, rel=1e-3)


@pytest.mark.parametrize(
    ("options", "support"),
    [
        (
            ["--obscuration", "0.3", "--spiders", "4", "--spider-width", "0.01"],
            PupilSupport(obscuration=0.3, spiders=4, spider_width=0.01),
        ),
        (
            ["--segments", "1", "--segment-gap", "0.02"],
            PupilSupport(segment_rings=1, segment_gap=0.02),
        ),
    ],
)
def test_the_support_options_are_recorded_and_shape_the_frame(tmp_path, options, support):
    clear = read_frame(simulate(tmp_path / "clear.fits"))
    shaped = read_frame(simulate(tmp_path / "shaped.fits", *options))
    assert shaped.support == support
    # Less of the main pupil transmits, so less light reaches the detector.
    assert shaped.data.sum() < 0.95 * clear.data.sum()


def test_bad_support_options_name_the_problem(tmp_path, capsys):
    argv = ["simulate", "--out", str(tmp_path / "f.fits"), *SMALL, "--spiders", "3"]
    assert main(argv) == 2
    # The option the user typed, not the library's field (spider_width).
    assert "--spiders 3 needs --spider-width" in capsys.readouterr().err


def test_retrieve_uses_the_support_recorded_in_the_frame(tmp_path, capsys):
    path = simulate(tmp_path / "seg.fits", "--segments", "1", "--segment-gap", "0.02")

    def pupil_pixels(*options):
        capsys.readouterr()
        assert main(["retrieve", str(path), "--json", *options]) == 0
        return json.loads(capsys.readouterr().out)["pupil_pixels"]

    explicit = pupil_pixels("--segments", "1", "--segment-gap", "0.02")
    assert explicit < 0.95 * math.pi * 20**2  # the gaps and corners are out of the disk
    assert pupil_pixels() == explicit


def test_a_design_magnitude_counts_the_layouts_own_reference_amplitude(tmp_path):
    frame = read_frame(simulate(tmp_path / "star.fits", FIZEAU, "--magnitude", "6"))
    arms = load_design(FIZEAU).arms
    assert arms.amplitude_ratio != 1.0  # the arms reflect on different mirror counts
    area = collecting_area(arms.geometry, arms.amplitude_ratio)
    assert frame.extra["PHOTONS"] == pytest.approx(photons_per_frame(6.0, "V", area, 0.01))


@pytest.mark.parametrize("samples", ["1", "2.9"])
def test_too_few_pupil_samples_are_refused_before_a_frame_is_written(tmp_path, capsys, samples):
    # Below three map pixels across 2R, tiwfs retrieve refuses the frame: simulate says so first.
    out = tmp_path / "coarse.fits"
    with pytest.raises(SystemExit) as exit_:
        main(["simulate", "--out", str(out), "--n", "128", "--pupil-samples", samples])
    assert exit_.value.code == 2
    assert f"argument --pupil-samples: '{samples}' is outside [3, inf)" in capsys.readouterr().err
    assert not out.exists()


def test_a_saturated_cube_records_its_clipped_pixels_summed_over_the_planes(tmp_path, capsys):
    # Each plane saturates a different number of pixels; the cube's one NSATUR card holds
    # their sum (it refused to write the cube before), counted here from the data itself:
    # clipped pixels sit at the cube's top value.
    out = tmp_path / "cube.fits"
    argv = ["simulate", "--n", "128", "--pupil-samples", "24", "--photons", "1e9",
            "--phase-steps", "0", "2", "4", "--seed", "1", "--out", str(out)]  # fmt: skip
    assert main(argv) == 0
    with fits.open(out) as hdul:
        cube, header = hdul[0].data, hdul[0].header
    clipped = [int(np.count_nonzero(plane == cube.max())) for plane in cube]
    assert len(set(clipped)) > 1 and min(clipped) > 0
    assert header["NSATUR"] == sum(clipped)
    err = capsys.readouterr().err
    assert all(f"warning: {count} saturated pixel(s)" in err for count in clipped)
    frames, _ = read_frame_cube(out)
    assert all(frame.extra["NSATUR"] == sum(clipped) for frame in frames)


def _retrieved(tmp_path, frame):
    """The WFE map ``tiwfs retrieve`` writes for ``frame``, and its pupil coordinates / R."""
    out = tmp_path / f"wfe-{frame.stem}.fits"
    assert main(["retrieve", str(frame), "--out", str(out)]) == 0
    wfe = read_wfe(out)
    x, y = wfe.coordinates()
    radius = load_design(FIZEAU).arms.geometry.pupil_radius
    return wfe.wfe, np.hypot(*np.meshgrid(x, y)) / radius


@pytest.mark.parametrize("added", ["--zernike", "--wfe"])
def test_a_design_frame_adds_the_zernike_and_wfe_options_to_its_main_arm(tmp_path, added):
    # Retrieved (an independent path: the sensor's eq. 17), the frame with 0.1 wave of
    # defocus minus the frame without is that defocus on the annulus, up to a piston.
    wavelength = load_design(FIZEAU).arms.wavelength
    radius = load_design(FIZEAU).arms.geometry.pupil_radius
    if added == "--zernike":
        option = ["--zernike", "4=0.1"]
    else:
        axis = (np.arange(81) - 40) * (2 * radius / 64)
        rho2 = (axis[None, :] ** 2 + axis[:, None] ** 2) / radius**2
        defocus = 0.1 * wavelength * math.sqrt(3) * (2 * rho2 - 1)
        write_wfe(tmp_path / "z4.fits", defocus, 2 * radius / 64, (40, 40), wavelength, None)
        option = ["--wfe", str(tmp_path / "z4.fits")]
    plain, rho = _retrieved(tmp_path, simulate(tmp_path / "plain.fits", FIZEAU))
    aberrated, _ = _retrieved(tmp_path, simulate(tmp_path / "added.fits", FIZEAU, *option))
    inner = (rho > 0.4) & (rho < 0.85)  # clear of both edges' convolution rims
    difference = (aberrated - plain)[inner]
    expected = 0.1 * wavelength * math.sqrt(3) * (2 * rho[inner] ** 2 - 1)
    residual = (difference - difference.mean()) - (expected - expected.mean())
    assert np.abs(residual).max() < 0.05 * np.ptp(expected)


def test_geometry_options_beside_a_design_are_refused_not_ignored(tmp_path, capsys):
    out = tmp_path / "f.fits"
    argv = ["simulate", FIZEAU, "--out", str(out), *SMALL, "--wavelength", "500nm"]
    err = rejected_by_argparse(capsys, [*argv, "--obscuration", "0.1"])
    assert f"--wavelength, --obscuration: {FIZEAU} sets these itself" in err
    assert not out.exists()
