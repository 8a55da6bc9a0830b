r"""Frames drawn by a path that no reconstructor of the comparison models (issue 22, Wanted 4).

The default rows of ``tiwfs compare`` simulate their frames with the very transform their
reconstructor inverts: Gerchberg-Saxton and phase diversity fit the FFT of the case's pupil
samples that made their images, and the tiwfs frames are the pixel-centre images of the pupil
samples that the deconvolution's model matches exactly.  This module draws them otherwise:

* **a finer pupil**: every case sample split into :data:`PUPIL_FACTOR` x :data:`PUPIL_FACTOR`
  (odd, so that the case's samples are among the fine ones); the aperture evaluated from its
  geometry (``case.aperture.inside``) at the fine samples, a binary edge that is grey at the
  case's resolution; the wavefront interpolated by cubic splines within each isolated region
  of the pupil (each segment on its own, so that a step stays a step), the region first
  extended past its edge by its nearest values (:func:`fine_pupil`);
* **pixel integration**: the focal field evaluated by matrix Fourier transforms at
  :data:`PIXEL_FACTOR` x :data:`PIXEL_FACTOR` points per detector pixel, on the detector's own
  coordinates (no FFT period), its intensity summed over each pixel (:func:`binned_image`);
  light falling off the detector is lost.

The reconstructors keep their own models (the case's binary samples, pixel-centre FFT images):
the difference is the model error a real instrument would show them.  The tiwfs frames come
out of :func:`fine_tiwfs_frames`, with :func:`~tiwfs.analysis.comparison.tiwfs_sensors.
simulate_frames`' signature; the focal-plane images out of :func:`fine_focal_image`; the
Shack-Hartmann spots go through the lenslets of the fine pupil
(:meth:`~tiwfs.analysis.comparison.shack_hartmann_sensor.ShackHartmannSensor.measure`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.ndimage import distance_transform_edt, map_coordinates

from tiwfs.analysis.comparison.cases import ComparisonCase
from tiwfs.analysis.comparison.sensors import read_out
from tiwfs.analysis.comparison.tiwfs_sensors import case_sampling, reference_diameter
from tiwfs.analysis.paper.cases import BASELINE
from tiwfs.optics.io.frame import Frame
from tiwfs.optics.pupil.grid import PupilGrid
from tiwfs.optics.pupil.sampling import Geometry
from tiwfs.optics.sensors.focal_plane import FocalPlane, defocus_phase

#: Fine pupil samples per case sample, per axis (odd: the case's samples are fine samples).
PUPIL_FACTOR = 3
#: Field points per detector pixel, per axis, whose intensities each pixel sums.
PIXEL_FACTOR = 3
#: Who draws a comparison row's frames: its reconstructor's own model, or this module.
FRAME_PATHS = ("model", "fine")
#: Appended to the label of a row whose frames this module draws.
FINE_LABEL = " [fine frames]"
#: What the docs and the row labels say drew these frames.
PATH = (
    f"{PUPIL_FACTOR}x finer pupil (binary edges from the aperture's geometry), "
    f"{PIXEL_FACTOR}x{PIXEL_FACTOR} points integrated per pixel"
)


@dataclass(frozen=True)
class FinePupil:
    """A case's pupil on the finer grid: its transmission and its wavefront."""

    grid: PupilGrid
    amplitude: np.ndarray  # 0/1 from the aperture's geometry
    opd: np.ndarray  # metres, 0 where nothing transmits


def fine_grid(grid: PupilGrid, factor: int = PUPIL_FACTOR) -> PupilGrid:
    """``grid`` with each sample split ``factor x factor`` (the same coordinates' origin)."""
    return PupilGrid(grid.n * factor, grid.pixel / factor, grid.origin * factor + (factor - 1) / 2)


def _regions(case: ComparisonCase, x: np.ndarray, y: np.ndarray) -> np.ndarray:
    """Region number of each point (-1 outside): the segment, or 0 for a connected pupil."""
    if case.segments is not None:
        return case.segments.labels(x, y)
    return np.where(case.aperture.inside(x, y), 0, -1)


def interpolated_opd(case: ComparisonCase, x: np.ndarray, y: np.ndarray) -> np.ndarray:
    """The case's OPD (m) at the points ``(x, y)`` (m), 0 outside the aperture.

    Within each region (:func:`_regions`) a cubic spline through the case's samples of that
    region, extended past its edge by their nearest values (so that a sample outside the
    support, 0 in ``case.opd``, pulls no edge value down and segments do not mix).
    """
    x, y = np.broadcast_arrays(x, y)
    coarse_x, coarse_y = case.grid.coordinates()
    coarse = np.where(case.support, _regions(case, *np.broadcast_arrays(coarse_x, coarse_y)), -1)
    fine = _regions(case, x, y)
    # Fractional case-grid indices of the points.
    origin, pixel = case.grid.origin, case.grid.pixel
    index = np.stack([y / pixel + origin, x / pixel + origin])
    out = np.zeros(x.shape)
    for label in np.unique(fine[fine >= 0]):
        inside = coarse == label
        if not inside.any():  # a region thinner than the case's samples: its nearest sample
            inside = case.support
        _, nearest = distance_transform_edt(~inside, return_indices=True)
        extended = case.opd[nearest[0], nearest[1]]
        here = fine == label
        out[here] = map_coordinates(extended, index[:, here], order=3, mode="nearest")
    return out


def fine_pupil(case: ComparisonCase, factor: int = PUPIL_FACTOR) -> FinePupil:
    """The case's pupil and wavefront on the grid ``factor`` times finer (module text)."""
    grid = fine_grid(case.grid, factor)
    x, y = grid.mesh()
    amplitude = case.aperture.inside(x, y).astype(float)
    opd = np.where(amplitude > 0, interpolated_opd(case, x, y), 0.0)
    return FinePupil(grid, amplitude, opd)


def _transform(points: np.ndarray, samples: np.ndarray, scale: float) -> np.ndarray:
    """``exp(-2 i pi u x)`` of focal points ``u = points * scale`` and pupil ``samples``."""
    return np.exp(-2j * np.pi * scale * np.outer(points, samples)).astype(np.complex64)


def subpixel_points(count: int, centre: float, factor: int = PIXEL_FACTOR) -> np.ndarray:
    """Offsets (in pixels) from ``centre`` of ``factor`` equally spaced points in each of
    ``count`` pixels, pixel by pixel: the midpoints of the pixel's ``factor`` parts."""
    parts = (np.arange(factor) + 0.5) / factor - 0.5
    return (np.arange(count)[:, None] - centre + parts[None, :]).ravel()


def focal_field(
    field: np.ndarray, x: np.ndarray, y: np.ndarray, points: np.ndarray, scale: float
) -> np.ndarray:
    """The Fraunhofer field of ``field`` (on the pupil coordinates ``x`` columns, ``y`` rows)
    at the focal points ``points`` (the same on both axes) times ``scale`` (cycles per metre).
    """
    rows = _transform(points, y, scale)
    cols = _transform(points, x, scale)
    return (rows @ field.astype(np.complex64)) @ cols.T


def bin_pixels(intensity: np.ndarray, factor: int = PIXEL_FACTOR) -> np.ndarray:
    """Sum ``factor x factor`` blocks: what each detector pixel integrates."""
    n = intensity.shape[0] // factor
    return intensity.reshape(n, factor, n, factor).sum(axis=(1, 3), dtype=float)


def fine_focal_image(
    case: ComparisonCase,
    plane: FocalPlane,
    diversity: tuple[float, float] | None = None,
) -> np.ndarray:
    """The focal-plane image of ``case`` on ``plane``'s pixels, by the fine path.

    Parameters
    ----------
    case : ComparisonCase
    plane : FocalPlane
        The retriever's focal sampling: pixel ``1 / (size delta)`` cycles per metre, the zero
        frequency on pixel ``size // 2``.
    diversity : (radius, waves), optional
        A defocus of ``waves`` PTV over ``radius`` (m), evaluated on the fine samples.

    Returns
    -------
    ndarray, shape (size, size)
        Energy per pixel, in case pupil samples of unit transmission (the model image's unit).
    """
    pupil = fine_pupil(case)
    phase = 2 * math.pi * pupil.opd / case.wavelength
    if diversity is not None:
        phase = phase + defocus_phase(pupil.grid, *diversity)
    axis = pupil.grid.axis()
    points = subpixel_points(plane.size, plane.size // 2)
    scale = 1 / (plane.size * case.grid.pixel)
    field = focal_field(pupil.amplitude * np.exp(1j * phase), axis, axis, points, scale)
    # Parseval: |sum a (delta / k)^2 exp(..)|^2 (1 / (size delta k'))^2 is the energy of one
    # field point in m^2 of pupil; over delta^2, in case samples of unit transmission.
    norm = (pupil.grid.pixel / case.grid.pixel) ** 4 / (plane.size * PIXEL_FACTOR) ** 2
    return bin_pixels(np.abs(field) ** 2) * norm


def _tiwfs_fields(case: ComparisonCase, wavelength: float):
    """The main and reference arms' focal fields on the detector's sub-pixel points."""
    sampling = case_sampling(case, wavelength)
    geometry = Geometry(case.radius, reference_diameter(case) / 2, BASELINE)
    main = fine_pupil(case)
    axis = main.grid.axis()
    scale = sampling.pixel_pitch / (wavelength * sampling.focal_length)
    points = subpixel_points(sampling.n, sampling.n // 2)
    phase = 2 * math.pi * main.opd / wavelength
    main_field = focal_field(main.amplitude * np.exp(1j * phase), axis, axis, points, scale)
    # The reference: a disk of radius r at the baseline, on the fine pitch, from its geometry.
    r, (bx, by) = geometry.reference_radius, geometry.baseline_vector
    half = math.ceil(r / main.grid.pixel) + 1
    local = (np.arange(2 * half + 1) - half) * main.grid.pixel
    disk = (np.hypot(local[None, :], local[:, None]) <= r).astype(float)
    reference_field = focal_field(disk, local + bx, local + by, points, scale)
    return sampling, geometry, main_field, reference_field


#: The last case's fields: every tiwfs row and photon budget of one case reuses them.
_FIELDS: dict[tuple[str, float], tuple] = {}


def fine_tiwfs_frames(
    case: ComparisonCase,
    wavelength: float,
    photons: float,
    steps: tuple[float, ...] | None,
    rng: np.random.Generator,
) -> tuple[list[Frame], float]:
    """:func:`~tiwfs.analysis.comparison.tiwfs_sensors.simulate_frames` by the fine path.

    The main arm is :func:`fine_pupil`, the reference a binary disk of radius ``r`` on the
    same fine pitch at the baseline; each step multiplies the reference field by
    ``exp(i step)``; the frames integrate :data:`PIXEL_FACTOR` squared points per pixel.  The
    photons as there: the budget through the main pupil, the reference's area at the same
    density on top, shared equally by the frames.
    """
    key = (case.name, float(wavelength))
    if key not in _FIELDS:
        _FIELDS.clear()  # one case at a time: the fields are 2 x 75 MB
        _FIELDS[key] = _tiwfs_fields(case, wavelength)
    sampling, geometry, main_field, reference_field = _FIELDS[key]
    main_area = case.transmitted_area
    reference_area = math.pi * geometry.reference_radius**2
    received = photons / main_area * (main_area + reference_area)
    frames = []
    for step in (0.0,) if steps is None else steps:
        total = main_field + np.complex64(np.exp(1j * step)) * reference_field
        image = bin_pixels(total.real**2 + total.imag**2)
        data = read_out(image, received / (1 if steps is None else len(steps)), rng)
        frames.append(
            Frame(
                data.astype(np.float32),
                sampling.wavelength,
                sampling.focal_length,
                sampling.pixel_pitch,
                geometry,
            )
        )
    return frames, received
