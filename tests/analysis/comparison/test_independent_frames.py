"""The independent frame path against analytic optics, and against the model path it replaces.

Truths: the case's own samples are among the fine ones; a piston-only segment keeps its piston
on every fine sample (no step smeared); a disk's aperture area is pi R^2; the in-focus image of
a clear disk is the Airy pattern ``A^2 [2 J1(v) / v]^2`` integrated over each pixel; a tilt
moves the image's centroid by ``alpha / lambda`` cycles per metre (the mean gradient).
"""

import math
from dataclasses import replace

import numpy as np
import pytest
from scipy.special import j1

from tiwfs.analysis.comparison.cases import build_case
from tiwfs.analysis.comparison.independent_frames import (
    PUPIL_FACTOR,
    fine_focal_image,
    fine_pupil,
    fine_tiwfs_frames,
)
from tiwfs.analysis.comparison.tiwfs_sensors import on_case_grid, simulate_frames
from tiwfs.optics.retrieval.retriever import Retriever
from tiwfs.optics.sensors.focal_plane import FocalPlane, focal_image


@pytest.fixture(scope="module")
def disk():
    """Case 1's disk with a flat wavefront."""
    case = build_case("defocus-2.0")
    return replace(case, phase=np.zeros(case.grid.shape))


@pytest.mark.parametrize("name", ["table1-case4", "segments-2.0"])
def test_the_case_samples_are_fine_samples(name):
    case = build_case(name)
    pupil = fine_pupil(case)
    middle = PUPIL_FACTOR // 2
    nodes = pupil.opd[middle::PUPIL_FACTOR, middle::PUPIL_FACTOR]
    both = case.support & (pupil.amplitude[middle::PUPIL_FACTOR, middle::PUPIL_FACTOR] > 0)
    np.testing.assert_allclose(nodes[both], case.opd[both], rtol=0, atol=1e-15)


def test_segment_pistons_stay_sharp_on_the_fine_pupil():
    case = build_case("segments-2.0")
    pupil = fine_pupil(case)
    x, y = pupil.grid.mesh()
    labels = case.segments.labels(x, y)
    coarse_x, coarse_y = case.grid.mesh()
    coarse = case.segments.labels(coarse_x, coarse_y)
    for k in range(len(case.segments.centres)):
        piston = np.median(case.opd[coarse == k])
        np.testing.assert_allclose(pupil.opd[labels == k], piston, rtol=0, atol=1e-15)


def test_the_fine_aperture_has_the_disks_area(disk):
    pupil = fine_pupil(disk)
    area = pupil.amplitude.sum() * pupil.grid.pixel**2
    assert area == pytest.approx(math.pi * disk.aperture.radius**2, rel=2e-3)


def airy_pixel(radius: float, du: float, offset: tuple[int, int], points: int = 41) -> float:
    """``A^2 [2 J1(v)/v]^2`` (v = 2 pi R rho) integrated over the pixel ``offset`` of side
    ``du`` (cycles per metre) by a ``points``-point midpoint rule per axis, m^2."""
    parts = ((np.arange(points) + 0.5) / points - 0.5) * du
    u = offset[1] * du + parts[None, :]
    v = offset[0] * du + parts[:, None]
    arg = 2 * np.pi * radius * np.hypot(u, v)
    amplitude = np.where(arg > 0, 2 * j1(arg) / np.where(arg > 0, arg, 1.0), 1.0)
    area = np.pi * radius**2
    return float((area**2 * amplitude**2).sum() * (du / points) ** 2)


def test_the_in_focus_image_of_a_disk_is_the_pixel_integrated_airy_pattern(disk):
    plane = FocalPlane.nyquist(disk.grid.n)
    image = fine_focal_image(disk, plane)
    du = 1 / (plane.size * disk.grid.pixel)
    centre = plane.size // 2
    for offset in [(0, 0), (0, 1), (1, 1), (0, 3), (2, -5)]:
        # Energy in m^2 of pupil, over one case sample's area: the image's unit.
        expected = airy_pixel(disk.aperture.radius, du, offset) / disk.grid.pixel**2
        measured = image[centre + offset[0], centre + offset[1]]
        assert measured == pytest.approx(expected, rel=0.01 if offset == (0, 0) else 0.05)
    # ... which the pixel-centre model image is not: its central pixel is brighter.
    model = focal_image(plane, disk.amplitude, disk.phase)
    assert model[centre, centre] > 1.05 * image[centre, centre]


def test_a_tilt_moves_the_image_by_alpha_over_lambda(disk):
    plane = FocalPlane.nyquist(disk.grid.n)
    du = 1 / (plane.size * disk.grid.pixel)
    shift = 2.5  # pixels
    x, _ = disk.grid.mesh()
    alpha = shift * du * disk.wavelength  # OPD slope
    tilted = replace(disk, phase=2 * np.pi * alpha * x / disk.wavelength * disk.support)
    image = fine_focal_image(tilted, plane)
    columns = np.arange(plane.size) - plane.size // 2
    centroid = float((image.sum(axis=0) * columns).sum() / image.sum())
    assert centroid == pytest.approx(shift, abs=0.05)


@pytest.fixture(scope="module")
def case1_frames():
    case = build_case("table1-case1")
    fine, received = fine_tiwfs_frames(case, case.wavelength, 1e12, None, np.random.default_rng(1))
    model, model_received = simulate_frames(
        case, case.wavelength, 1e12, None, np.random.default_rng(1)
    )
    return case, fine, received, model, model_received


def test_tiwfs_frames_carry_the_model_paths_instrument_and_photons(case1_frames):
    _, fine, received, model, model_received = case1_frames
    assert fine[0].data.shape == model[0].data.shape
    assert fine[0].geometry == model[0].geometry and fine[0].sampling == model[0].sampling
    # The budget plus the reference's light at the same density, as the model path counts it
    # (analytic areas here, pixel areas there).
    assert received == pytest.approx(model_received, rel=2e-3)
    assert float(fine[0].data.sum()) == pytest.approx(received, rel=1e-3)


def test_tiwfs_frames_differ_from_the_model_but_give_the_same_wavefront(case1_frames):
    case, fine, _, model, _ = case1_frames
    # Pixel integration and the fine edges: a few % of the peak, far above 1e12 photons' noise.
    difference = np.abs(fine[0].data - model[0].data).max() / model[0].data.max()
    assert difference > 0.01
    errors = []
    for frames in (fine, model):
        retrieval = Retriever.for_frame(frames[0], support=case.aperture).retrieve(frames[0])
        phase = on_case_grid(retrieval, case)
        covered = case.support & np.isfinite(phase)
        residual = (phase - case.phase)[covered]
        errors.append(float(np.std(residual)) / (2 * np.pi))
    # The plain method's own error (0.019 waves on case 1, Table 1) dominates both.
    assert errors[0] < 0.03 and errors[1] < 0.03
