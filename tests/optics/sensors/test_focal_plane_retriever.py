"""The focal-plane sensor objects: frames in, the wavefront out, on known small aberrations.

Truths: noiseless images of a known low-order wavefront (Zernike modes given in waves RMS)
come back to lambda/100 RMS (the odd part from one in-focus frame; the even part too, with
its sign, when a defocused frame is added); the noise floor is the photon-noise formula
``pixels (1/4 + sigma_r^2 / 2) / photons``.
"""

import math

import numpy as np
import pytest

from tiwfs.optics.pupil.grid import PupilGrid
from tiwfs.optics.pupil.zernike import synthesize
from tiwfs.optics.sensors.focal_plane import FocalPlane, focal_image
from tiwfs.optics.sensors.focal_plane_retriever import (
    GerchbergSaxtonRetriever,
    PhaseDiversityRetriever,
    noise_floor,
)
from tiwfs.optics.sensors.phase_retrieval import MISFIT_FLOOR

N = 48
RADIUS = 22.0  # pupil pixels
GRID = PupilGrid(N, 1e-2)
X, Y = GRID.coordinates()
SUPPORT = np.hypot(*GRID.mesh()) <= RADIUS * GRID.pixel
AMPLITUDE = SUPPORT.astype(float)
WAVELENGTH = 1e-6


def wavefront(waves: dict[int, float]) -> np.ndarray:
    return 2 * math.pi * synthesize(waves, X, Y, RADIUS * GRID.pixel, SUPPORT)


def error_waves(result, truth: np.ndarray) -> float:
    """RMS over the mask of the map (m) minus the truth (rad), piston removed, in waves."""
    residual = (result.wfe / WAVELENGTH - truth / (2 * math.pi))[result.mask]
    return float(np.std(residual))


ODD = {2: 0.04, 3: -0.03, 7: 0.05, 8: -0.03}  # tilts and comas, waves RMS
EVEN = {4: 0.05, 5: -0.04, 11: 0.02}  # defocus, astigmatism, spherical


def test_gerchberg_saxton_recovers_an_odd_aberration():
    truth = wavefront(ODD)
    retriever = GerchbergSaxtonRetriever(GRID, AMPLITUDE, WAVELENGTH, max_iterations=300)
    image = focal_image(retriever.plane, AMPLITUDE, truth)
    result = retriever.retrieve(image * 1e6)  # any flux
    assert error_waves(result, truth) < 0.01
    assert result.method == "Gerchberg-Saxton"
    assert 1 <= result.computed["iterations"] <= 300 and result.computed["frames"] == 1
    assert np.isnan(result.wfe[~SUPPORT]).all()
    np.testing.assert_array_equal(result.x, GRID.axis())


def test_phase_diversity_recovers_even_aberrations_with_their_sign():
    truth = wavefront({**ODD, **EVEN})
    retriever = PhaseDiversityRetriever.defocused(GRID, AMPLITUDE, WAVELENGTH, 1.0)
    frames = [focal_image(retriever.plane, AMPLITUDE, truth, d) for d in retriever.diversities]
    result = retriever.retrieve(frames)
    assert error_waves(result, truth) < 0.01
    # ... and not its twin: the even part flipped would be off by twice its RMS.
    flipped = wavefront({**ODD, **{j: -v for j, v in EVEN.items()}})
    assert error_waves(result, flipped) > 0.05
    assert result.computed["frames"] == 2 and result.computed["converged"]


def test_the_noise_floor_is_the_photon_formula_and_absent_without_photons():
    truth = wavefront(ODD)
    retriever = GerchbergSaxtonRetriever(
        GRID, AMPLITUDE, WAVELENGTH, max_iterations=5, read_noise=2.0
    )
    image = focal_image(retriever.plane, AMPLITUDE, truth) * 1e5
    pixels = retriever.plane.pixels
    assert noise_floor(pixels, 1e7, 2.0) == pytest.approx(pixels * (0.25 + 2.0**2 / 2) / 1e7)
    given = retriever.retrieve(image, photons=1e7).computed["noise_floor"]
    assert given == pytest.approx(pixels * 2.25 / 1e7)
    assert retriever.retrieve(image).computed["noise_floor"] == MISFIT_FLOOR


def test_bad_input_is_refused_by_name():
    with pytest.raises(ValueError, match="amplitude shape"):
        GerchbergSaxtonRetriever(GRID, AMPLITUDE[:-1], WAVELENGTH)
    with pytest.raises(ValueError, match="read_noise"):
        GerchbergSaxtonRetriever(GRID, AMPLITUDE, WAVELENGTH, read_noise=-1.0)
    with pytest.raises(ValueError, match="focal plane of 40"):
        GerchbergSaxtonRetriever(GRID, AMPLITUDE, WAVELENGTH, plane=FocalPlane.nyquist(40))
    retriever = PhaseDiversityRetriever.defocused(GRID, AMPLITUDE, WAVELENGTH, 1.0)
    blank = np.ones((retriever.plane.size,) * 2)
    with pytest.raises(ValueError, match="one frame per diversity phase"):
        retriever.retrieve([blank])
    with pytest.raises(ValueError, match="photons"):
        retriever.retrieve([blank, blank], photons=0.0)
    with pytest.raises(ValueError, match="image 1 must be"):
        retriever.retrieve([blank, blank[:-1]])
