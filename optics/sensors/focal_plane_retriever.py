r"""Focal-plane phase retrieval as sensors: built once from the known pupil, frames in, map out.

:class:`GerchbergSaxtonRetriever` (one in-focus frame, error reduction) and
:class:`PhaseDiversityRetriever` (frames with known diversity phases, L-BFGS) hold what the
instrument knows: the pupil grid and transmission, the wavelength, the focal sampling
(:class:`~tiwfs.optics.sensors.focal_plane.FocalPlane`), the diversity phases and the
detector's read noise; ``retrieve`` runs :func:`~tiwfs.optics.sensors.phase_retrieval.
error_reduction` or :func:`~tiwfs.optics.sensors.phase_retrieval.phase_diversity` on the
measured frames and returns a :class:`~tiwfs.optics.sensors.sensor_map.SensorMap`.

Both stop once the amplitude misfit reaches the photon-noise floor (:func:`noise_floor`),
beyond which they would fit the noise.  The floor needs the photons the frames received, which
the caller gives (an exposure's expected count, or the frames' own total in electrons at QE 1);
without it the fit runs to :data:`~tiwfs.optics.sensors.phase_retrieval.MISFIT_FLOOR` (what a
noiseless frame allows).  It is not guessed from the frames: a frame scaled to any unit other
than photo-electrons would give a wrong floor and stop the fit early.
Nothing here simulates (tests/test_dependencies.py).
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from tiwfs.optics.pupil.grid import PupilGrid
from tiwfs.optics.pupil.zernike import zernike_basis
from tiwfs.optics.sensors.focal_plane import FocalPlane, defocus_phase
from tiwfs.optics.sensors.phase_retrieval import (
    MISFIT_FLOOR,
    FocalRetrieval,
    error_reduction,
    phase_diversity,
)
from tiwfs.optics.sensors.sensor_map import SensorMap, frame_data

#: Noll indices of phase diversity's default modal first stage (tip to spherical).
DIVERSITY_MODES = tuple(range(2, 12))


def noise_floor(pixels: int, photons: float, read_noise: float) -> float:
    """Expected amplitude misfit of a perfect fit: ``pixels (1/4 + sigma_r^2 / 2) / photons``.

    The square root of a Poisson count of mean ``N`` has a variance of about 1/4, and that of
    a dark pixel with read noise ``sigma_r`` (e-) about ``sigma_r^2 / 2`` after clipping at 0.
    """
    return pixels * (0.25 + read_noise**2 / 2) / photons


def support_radius(grid: PupilGrid, support: np.ndarray) -> float:
    """The pixel-centre radius (m) of ``support``: the farthest transmitting sample from the
    origin, over which :meth:`PhaseDiversityRetriever.defocused` spans its defocus."""
    x, y = grid.mesh()
    return float(np.hypot(x, y)[support].max())


class _FocalPlaneRetriever:
    """What both focal-plane sensors share: the known pupil, the plane, the noise floor."""

    method = ""

    def __init__(
        self,
        grid: PupilGrid,
        amplitude: np.ndarray,
        wavelength: float,
        plane: FocalPlane | None,
        read_noise: float,
    ) -> None:
        amplitude = np.asarray(amplitude, dtype=float)
        if amplitude.shape != grid.shape:
            raise ValueError(f"amplitude shape {amplitude.shape} differs from the grid's")
        if not (math.isfinite(wavelength) and wavelength > 0):
            raise ValueError(f"wavelength must be a finite number > 0, got {wavelength!r}")
        if not (math.isfinite(read_noise) and read_noise >= 0):
            raise ValueError(f"read_noise must be a finite number >= 0 e-, got {read_noise!r}")
        self.plane = FocalPlane.nyquist(grid.n) if plane is None else plane
        if self.plane.n != grid.n:
            raise ValueError(f"focal plane of {self.plane.n} pupil samples, grid of {grid.n}")
        self.grid, self.amplitude, self.support = grid, amplitude, amplitude > 0
        self.wavelength, self.read_noise = float(wavelength), float(read_noise)

    def _images(self, frames: Sequence[object]) -> list[np.ndarray]:
        return [frame_data(f, f"frame {k}") for k, f in enumerate(frames)]

    def _floor(self, images: list[np.ndarray], photons: float | None) -> float:
        """The noise floor of ``images`` receiving ``photons`` in all (None: noiseless)."""
        if photons is None:
            return MISFIT_FLOOR
        if not (math.isfinite(photons) and photons > 0):
            raise ValueError(f"photons must be a finite number > 0, got {photons!r}")
        return noise_floor(len(images) * self.plane.pixels, photons, self.read_noise)

    def _map(self, retrieval: FocalRetrieval, floor: float, frames: int) -> SensorMap:
        computed = {
            "iterations": retrieval.iterations,
            "converged": retrieval.converged,
            "stopping": retrieval.stopping,
            "misfit": retrieval.misfit,
            "noise_floor": floor,
            "frames": frames,
            "seconds": retrieval.seconds,
        }
        return SensorMap.on_grid(
            retrieval.phase, self.grid, self.support, self.wavelength, self.method, computed
        )


class GerchbergSaxtonRetriever(_FocalPlaneRetriever):
    """Gerchberg-Saxton error reduction on one in-focus frame with the known pupil.

    Parameters
    ----------
    grid : PupilGrid
        The pupil grid (origin on index ``n // 2``, as :class:`FocalPlane` expects).
    amplitude : ndarray, shape (n, n)
        Known pupil transmission.
    wavelength : float
        Wavelength (m).
    plane : FocalPlane, optional
        The focal sampling of the frames (default :meth:`FocalPlane.nyquist` of the grid).
    max_iterations : int
        Iteration limit, >= 1.
    read_noise : float
        Detector read noise (e- RMS per pixel), for the noise floor.
    """

    method = "Gerchberg-Saxton"

    def __init__(
        self,
        grid: PupilGrid,
        amplitude: np.ndarray,
        wavelength: float,
        *,
        plane: FocalPlane | None = None,
        max_iterations: int = 500,
        read_noise: float = 0.0,
    ) -> None:
        super().__init__(grid, amplitude, wavelength, plane, read_noise)
        if not isinstance(max_iterations, (int, np.integer)) or max_iterations < 1:
            raise ValueError(f"max_iterations must be an integer >= 1, got {max_iterations!r}")
        self.max_iterations = max_iterations

    def retrieve(self, frame: object, photons: float | None = None) -> SensorMap:
        """The wavefront of one in-focus frame (``size x size``, any flux, in e-).

        ``photons``: what the frame received, for the noise floor (None: fit as if noiseless).
        ``computed`` holds ``iterations``, ``converged``, ``stopping``, ``misfit``,
        ``noise_floor``, ``frames`` and ``seconds`` (see
        :class:`~tiwfs.optics.sensors.phase_retrieval.FocalRetrieval`).  Even aberrations
        come back only up to their sign (the twin ambiguity).
        """
        images = self._images([frame])
        floor = self._floor(images, photons)
        retrieval = error_reduction(
            images[0], self.amplitude, self.plane, self.max_iterations, floor=floor
        )
        return self._map(retrieval, floor, 1)


class PhaseDiversityRetriever(_FocalPlaneRetriever):
    """Phase diversity: frames with known diversity phases, the misfit minimised by L-BFGS.

    Parameters
    ----------
    grid, amplitude, wavelength, plane, read_noise
        As for :class:`GerchbergSaxtonRetriever`.
    diversities : sequence of ndarray, shape (n, n)
        The known phase (radians) added in each frame, zeros for an in-focus one.
    modes : ndarray, shape (k, n, n), optional
        A modal basis fitted first (its fit starts the pixel-wise one).
    max_iterations : int
        L-BFGS iteration limit of each stage, >= 1.
    tolerance : float
        Each stage stops when an iteration lowers the misfit by less than this fraction.
    """

    method = "phase diversity"

    def __init__(
        self,
        grid: PupilGrid,
        amplitude: np.ndarray,
        wavelength: float,
        diversities: Sequence[np.ndarray],
        *,
        modes: np.ndarray | None = None,
        plane: FocalPlane | None = None,
        max_iterations: int = 300,
        tolerance: float = 1e-6,
        read_noise: float = 0.0,
    ) -> None:
        super().__init__(grid, amplitude, wavelength, plane, read_noise)
        self.diversities = [np.asarray(d, dtype=float) for d in diversities]
        for k, known in enumerate(self.diversities):
            if known.shape != grid.shape:
                raise ValueError(f"diversity {k} shape {known.shape} differs from the grid")
        if not self.diversities:
            raise ValueError("phase diversity needs at least one diversity phase")
        self.modes, self.max_iterations, self.tolerance = modes, max_iterations, tolerance

    @classmethod
    def defocused(
        cls,
        grid: PupilGrid,
        amplitude: np.ndarray,
        wavelength: float,
        defocus_waves: float,
        mode_indices: Sequence[int] | None = DIVERSITY_MODES,
        **settings,
    ) -> PhaseDiversityRetriever:
        """An in-focus frame and one defocused by ``defocus_waves`` waves PTV.

        The defocus and the Noll modes ``mode_indices`` (None: no modal stage) span the
        support's pixel-centre radius; ``settings`` as for the constructor.
        """
        support = np.asarray(amplitude) > 0
        x, y = grid.mesh()
        radius = support_radius(grid, support)
        diversities = [np.zeros(grid.shape), defocus_phase(grid, radius, defocus_waves)]
        modes = None
        if mode_indices is not None:
            modes = zernike_basis(tuple(mode_indices), x, y, radius, support)
        return cls(grid, amplitude, wavelength, diversities, modes=modes, **settings)

    def retrieve(self, frames: Sequence[object], photons: float | None = None) -> SensorMap:
        """The wavefront of the frames, one per diversity phase, in the same order.

        ``photons``: what all the frames received together, for the noise floor (None: fit as
        if noiseless); ``computed`` as for :meth:`GerchbergSaxtonRetriever.retrieve`
        (``iterations`` counts both stages).
        """
        if len(frames) != len(self.diversities):
            raise ValueError(
                f"phase diversity needs one frame per diversity phase: got {len(frames)} frames "
                f"for {len(self.diversities)} diversities"
            )
        images = self._images(frames)
        floor = self._floor(images, photons)
        retrieval = phase_diversity(
            images,
            self.diversities,
            self.amplitude,
            self.plane,
            self.modes,
            self.max_iterations,
            self.tolerance,
            floor=floor,
        )
        return self._map(retrieval, floor, len(images))
