"""The Shack-Hartmann sensor object: a frame in, the wavefront out, against first-order optics.

Truths: a tilt ``W = s_x x + s_y y`` moves every spot by ``f M (s_x, s_y)`` and is a plane,
which the zonal reconstruction (exact for quadratic wavefronts) returns as that plane; a
defocus ``W = c r^2`` comes back as itself (piston aside); a spot moved past the centre of
gravity's linear range is counted; a dark frame has nothing to measure.
"""

import math

import numpy as np
import pytest

from tiwfs.optics.io.frame import Frame
from tiwfs.optics.pupil.grid import PupilGrid
from tiwfs.optics.pupil.sampling import Geometry
from tiwfs.optics.sensors.shack_hartmann import LensletArray
from tiwfs.optics.sensors.shack_hartmann_retriever import ShackHartmannRetriever
from tiwfs.optics.sensors.shack_hartmann_spots import detector_image, spot_windows

WAVELENGTH = 0.6328e-6
DIAMETER = 0.5
SAMPLES = 64
GRID = PupilGrid(96, DIAMETER / SAMPLES)
X, Y = GRID.mesh()
AMPLITUDE = (np.hypot(X, Y) <= (SAMPLES - 1) / 2 * GRID.pixel).astype(float)
ARRAY = LensletArray.designed(8, 12, WAVELENGTH)


def sensor(**settings) -> ShackHartmannRetriever:
    return ShackHartmannRetriever(ARRAY, GRID, AMPLITUDE, WAVELENGTH, centroid_window=3, **settings)


def frame_of(retriever: ShackHartmannRetriever, opd: np.ndarray) -> np.ndarray:
    """The noiseless frame of ``opd`` (m): the spots' energy per pixel."""
    geometry = retriever.geometry
    phase = 2 * math.pi * opd / WAVELENGTH
    return detector_image(geometry, spot_windows(geometry, phase, WAVELENGTH))


def rms_waves(measured: np.ndarray, truth: np.ndarray, mask: np.ndarray) -> float:
    residual = (measured - truth)[mask]
    return float(np.std(residual)) / WAVELENGTH


def test_a_tilt_comes_back_as_its_plane_and_its_slope():
    retriever = sensor()
    unit = WAVELENGTH / retriever.geometry.size  # moves a spot by lambda f / d
    slope = (0.6 * unit, -0.9 * unit)
    opd = slope[0] * X + slope[1] * Y
    result = retriever.retrieve(frame_of(retriever, opd))
    full = retriever.geometry.illumination > 1 - 1e-9
    slopes = result.computed["slopes"]
    # The centroid pixel-locks by up to 0.02 lambda f / d (test_shack_hartmann.py).
    for measured, want in zip((slopes.x, slopes.y), slope, strict=True):
        assert np.abs(measured[full] - want).max() < 0.02 * unit
    assert rms_waves(result.wfe, opd, result.mask) < 0.01
    assert result.computed["out_of_range"] == 0
    assert result.computed["lenslets_used"] == result.computed["lenslets_valid"]


@pytest.mark.parametrize("reconstructor", ["zonal", "modal"])
def test_a_defocus_comes_back(reconstructor):
    retriever = sensor(reconstructor=reconstructor)
    radius = SAMPLES / 2 * GRID.pixel
    opd = 1.0 * WAVELENGTH * (X**2 + Y**2) / radius**2  # 1 wave PTV
    result = retriever.retrieve(frame_of(retriever, opd))
    truth = opd - opd[result.mask].mean()
    assert rms_waves(result.wfe, truth, result.mask) < 0.02
    assert result.method == f"Shack-Hartmann {reconstructor}"
    assert reconstructor[:5] in result.computed["reconstructor"]


def test_the_map_is_on_the_pupil_grid_in_metres_and_nan_outside_its_mask():
    retriever = sensor()
    result = retriever.retrieve(frame_of(retriever, np.zeros(GRID.shape)))
    np.testing.assert_array_equal(result.x, GRID.axis())
    np.testing.assert_array_equal(result.y, GRID.axis())
    np.testing.assert_array_equal(result.mask, AMPLITUDE > 0)
    assert np.isnan(result.wfe[~result.mask]).all()
    assert np.isfinite(result.wfe[result.mask]).all()
    np.testing.assert_allclose(result.phase, result.wfe * 2 * math.pi / WAVELENGTH)


def test_a_frame_container_is_read_like_its_array():
    retriever = sensor()
    unit = WAVELENGTH / retriever.geometry.size
    image = frame_of(retriever, 0.4 * unit * X)
    frame = Frame(image, WAVELENGTH, 1.0, 1e-5, Geometry(0.25, 0.01, 1.0))
    np.testing.assert_array_equal(retriever.retrieve(frame).wfe, retriever.retrieve(image).wfe)


def test_spots_past_the_linear_range_are_counted():
    retriever = sensor()
    unit = WAVELENGTH / retriever.geometry.size
    # The linear range is 6 - 2 = 4 pixels, 2 lambda f / d: a 2.5 lambda f / d tilt is past it.
    assert retriever.linear_range == pytest.approx(4.0)
    result = retriever.retrieve(frame_of(retriever, 2.5 * unit * X))
    assert result.computed["out_of_range"] > 0.9 * result.computed["lenslets_used"]


def test_a_dark_or_misshapen_frame_is_refused():
    retriever = sensor()
    with pytest.raises(ValueError, match="no lenslet received light"):
        retriever.retrieve(np.zeros((96, 96)))
    with pytest.raises(ValueError, match="differs from the lenslet detector"):
        retriever.retrieve(np.ones((90, 96)))
    with pytest.raises(ValueError, match="non-finite"):
        retriever.retrieve(np.full((96, 96), np.nan))


def test_bad_settings_are_refused_by_name():
    with pytest.raises(ValueError, match="reconstructor"):
        sensor(reconstructor="fried")
    with pytest.raises(ValueError, match="wavelength"):
        ShackHartmannRetriever(ARRAY, GRID, AMPLITUDE, -1.0)
    with pytest.raises(ValueError, match="centroid threshold"):
        sensor(centroid_threshold=1.0)
