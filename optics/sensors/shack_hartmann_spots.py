r"""Shack-Hartmann spots: the pupil field through the lenslets onto the detector, and read out.

Each lenslet's focal field is the Fraunhofer transform of its samples of the pupil field
``a exp(i phi)``, evaluated at the detector pixel centres by a matrix Fourier transform (no
FFT period to alias into the window)::

    E_ij(u, v) = sum_n a_n exp(i phi_n) exp(-2 i pi (x_n u + y_n v) / (lambda f))

with ``(x_n, y_n)`` the sample's offset from the lenslet centre at the lenslet plane (pupil
offset over ``M``) and ``(u, v)`` the pixel centre's offset from the lenslet's axis.  The
intensity is scaled by ``(delta p / (lambda f))^2`` (``delta`` the sample side at the lenslet
plane) so that one fully transmitting pupil sample carries one unit of energy, as in
:mod:`tiwfs.optics.propagation.fourier`.

The pupil samples are first split ``k x k`` (:func:`refinement`, the phase interpolated
bilinearly) so that the transform's period stays outside the window and a steep tilt is
resolved.  The samples are points: a fully lit square lenslet of ``K`` samples across gives
the Dirichlet kernel ``sin^2(pi t) / (K sin(pi t / K))^2`` per axis (``t = u d / lambda f``)
rather than the continuous aperture's ``sinc^2(t)``, 5 % brighter at ``t = 3`` for
``K = 24`` where both are below 1 % of the peak; a tilt moves it intact.

Each spot is computed over a window of three lenslets' pixels (its own and one neighbour on
every side) and added into the detector image there: light that a strong slope pushes into
a neighbour's pixels is cross-talk in that neighbour, as on a real sensor; light beyond the
neighbours or off the detector is lost.  The detector image then goes through
:meth:`tiwfs.optics.propagation.detector.Detector.expose` (pixel MTF, QE, Poisson, read noise, full
well, ADC), the same model as the tiwfs frames.
"""

from __future__ import annotations

import math
from functools import lru_cache
from typing import NamedTuple

import numpy as np
from scipy.ndimage import map_coordinates

from tiwfs.optics.propagation.detector import Detector, Exposure
from tiwfs.optics.pupil.sampling import require_positive
from tiwfs.optics.sensors.shack_hartmann import LensletGeometry

#: Lenslets' pixels each spot is computed over, per axis: its own and one neighbour each side.
GUARD = 3


def refinement(geometry: LensletGeometry, wavelength: float) -> int:
    """Pupil-sample split factor that keeps the transform's period past the guarded window.

    The matrix Fourier transform of samples ``delta`` apart repeats every
    ``lambda f / delta`` at the detector, i.e. every ``q m`` pixels for ``m`` samples across a
    lenslet: the spot's copies must stay out of its ``3 n_w``-pixel window with a lenslet's
    margin, so ``q m k >= 4 n_w``.  A split sample also resolves a steep tilt, which a few
    samples per lenslet would alias.
    """
    array = geometry.array
    across = geometry.size / geometry.grid.pixel
    period = array.spot_sampling(wavelength) * across
    return max(1, math.ceil((GUARD + 1) * array.pixels / period))


class _SpotTransform(NamedTuple):
    """What the spots of one geometry at one wavelength need besides the phase."""

    factor: int  # pupil-sample split (:func:`refinement`)
    fine: LensletGeometry  # the lenslets on the split grid
    coordinates: np.ndarray  # (2, n k, n k) coarse-grid (row, column) of every split sample
    weight: np.ndarray  # bilinear weight of the transmitting coarse samples at each of them
    mft_y: np.ndarray  # (N, W, m) row transforms, complex64
    mft_x: np.ndarray  # (N, m, W) column transforms, complex64
    norm: float  # energy per |E|^2: a coarse unit-transmission sample carries one unit


@lru_cache(maxsize=4)
def _spot_transform(geometry: LensletGeometry, wavelength: float) -> _SpotTransform:
    """The set-up of :func:`spot_windows`, built once per geometry and wavelength.

    A sensor takes frame after frame with the same lenslets: the split grid, the
    interpolation weights and the transform matrices do not depend on the phase.  The cache
    is keyed on the geometry's identity (it is frozen and compares by identity).
    """
    factor = refinement(geometry, wavelength)
    fine = geometry.refined(factor)
    n = geometry.grid.n
    index = (np.arange(n * factor) + 0.5) / factor - 0.5
    coordinates = np.stack(np.meshgrid(index, index, indexing="ij"))
    inside = (geometry.amplitude > 0).astype(float)
    weight = map_coordinates(inside, coordinates, order=1, mode="nearest")
    array = geometry.array
    width = GUARD * array.pixels
    u = (np.arange(width) - (width - 1) / 2) * array.pixel_pitch
    scale = 2 * np.pi / (wavelength * array.focal_length * geometry.magnification)
    dx, dy = fine.offsets()
    # Single precision: its rounding (1e-7 of the peak) is far below any photon noise.
    mft_y = np.exp(-1j * scale * u[None, :, None] * dy[:, None, :]).astype(np.complex64)
    mft_x = np.exp(-1j * scale * dx[:, :, None] * u[None, None, :]).astype(np.complex64)
    sample = fine.grid.pixel / geometry.magnification
    # A coarse sample of unit transmission carries unit energy, shared by factor^2 fine ones.
    norm = (sample * array.pixel_pitch / (wavelength * array.focal_length)) ** 2 / factor**2
    return _SpotTransform(factor, fine, coordinates, weight, mft_y, mft_x, norm)


def _refined_phase(
    geometry: LensletGeometry, phase: np.ndarray, set_up: _SpotTransform
) -> np.ndarray:
    """``phase`` (rad) interpolated bilinearly onto the split grid of ``set_up``.

    Only transmitting samples enter (a normalised interpolation), so that a pupil edge does
    not mix in the values outside the support.
    """
    if set_up.factor == 1:
        return phase
    inside = geometry.amplitude > 0
    values = map_coordinates(
        np.where(inside, phase, 0.0), set_up.coordinates, order=1, mode="nearest"
    )
    with np.errstate(invalid="ignore", divide="ignore"):
        fine = values / set_up.weight
    return np.where(set_up.weight > 0, fine, 0.0)


def _separable_transform(blocks: np.ndarray, mft_y: np.ndarray, mft_x: np.ndarray) -> np.ndarray:
    """``mft_y[i] @ blocks[i, j] @ mft_x[j]`` for every lenslet ``(i, j)``, shape (N, N, W, W).

    Written as one matrix product per lenslet column, then one per lenslet row (2 N large
    products rather than 2 N^2 small ones, which a threaded BLAS runs 20 to 50 times slower on
    a loaded machine: measured 2.3 s against 0.1 s for 16 x 16 lenslets).
    """
    count, width, samples = mft_y.shape
    columns = blocks.transpose(1, 0, 2, 3).reshape(count, count * samples, samples)
    half = (columns @ mft_x).reshape(count, count, samples, width)  # [j, i, row, w]
    rows = half.transpose(1, 2, 0, 3).reshape(count, samples, count * width)
    full = (mft_y @ rows).reshape(count, width, count, width)  # [i, v, j, w]
    return full.transpose(0, 2, 1, 3)


def spot_windows(geometry: LensletGeometry, phase: np.ndarray, wavelength: float) -> np.ndarray:
    """Each lenslet's spot intensity over its guarded window.

    Parameters
    ----------
    geometry : LensletGeometry
        The lenslets on the pupil grid; its amplitude is the pupil transmission.
    phase : ndarray, shape (n, n)
        Pupil phase (rad) on the geometry's grid (unwrapped: it is interpolated).
    wavelength : float
        Wavelength (m).

    Returns
    -------
    ndarray, shape (N, N, W, W)
        Energy per pixel (``W = 3 n_w``; pixel ``(W - 1) / 2`` on each axis is the lenslet's
        axis), indexed ``[i, j, y, x]``; a whole period of the transform holds the lenslet's
        ``sum |a|^2`` (in coarse pupil samples).
    """
    require_positive(wavelength=wavelength)
    phase = np.asarray(phase, dtype=float)
    if phase.shape != geometry.grid.shape:
        raise ValueError(f"phase shape {phase.shape} differs from the grid {geometry.grid.shape}")
    if not np.all(np.isfinite(phase[geometry.amplitude > 0])):
        raise ValueError("phase must be finite wherever the pupil transmits")
    set_up = _spot_transform(geometry, float(wavelength))
    fine = set_up.fine
    field = fine.amplitude * np.exp(1j * _refined_phase(geometry, phase, set_up))
    blocks = fine.blocks(field).astype(np.complex64)
    focal = _separable_transform(blocks, set_up.mft_y, set_up.mft_x)
    return (focal.real.astype(float) ** 2 + focal.imag.astype(float) ** 2) * set_up.norm


def detector_image(geometry: LensletGeometry, windows: np.ndarray) -> np.ndarray:
    """The ``(N n_w) x (N n_w)`` detector image: every guarded spot window added in place.

    Lenslet ``(i, j)`` owns rows ``i n_w .. (i + 1) n_w - 1`` and the same columns in ``j``.
    """
    count, pixels = geometry.array.subapertures, geometry.array.pixels
    pieces = windows.reshape(count, count, GUARD, pixels, GUARD, pixels)
    tiles = np.zeros((count + GUARD - 1, count + GUARD - 1, pixels, pixels))
    for a in range(GUARD):
        for b in range(GUARD):
            tiles[a : a + count, b : b + count] += pieces[:, :, a, :, b, :]
    edge = GUARD // 2
    inner = tiles[edge : edge + count, edge : edge + count]
    return inner.transpose(0, 2, 1, 3).reshape(count * pixels, count * pixels)


def expose_spots(
    geometry: LensletGeometry,
    phase: np.ndarray,
    wavelength: float,
    photons: float,
    detector: Detector,
    rng: np.random.Generator | int,
) -> Exposure:
    """One Shack-Hartmann frame: the spots of ``phase`` read out by ``detector``.

    Parameters
    ----------
    geometry, phase, wavelength
        As in :func:`spot_windows`.
    photons : float
        Expected photons entering the lenslet array, i.e. carried by the pupil's whole
        energy ``sum |a|^2`` (>= 0); light lost off the detector is lost from it.
    detector : Detector
        The detector model.
    rng : numpy.random.Generator or int
        Random source; the same seed gives the same frame.
    """
    if not (np.isfinite(photons) and photons >= 0):
        raise ValueError(f"photons must be a finite number >= 0, got {photons!r}")
    image = detector_image(geometry, spot_windows(geometry, phase, wavelength))
    energy = float(np.sum(geometry.amplitude**2))
    image *= photons / energy
    # expose() normalises the image to the photon count it is given: give it the image's own
    # total so that the light lost off the detector stays lost.
    return detector.expose(image, float(image.sum()), rng)
