"""The focal-plane rows of the comparison: Gerchberg-Saxton and phase diversity.

Configuration: the case's pupil map zero-padded to the smallest fast FFT size at least twice
the grid (:meth:`~tiwfs.optics.sensors.focal_plane.FocalPlane.nyquist`: 270 x 270 for 134-pixel
grids, Nyquist-sampled images, no aliasing of the intensity); every focal pixel is read.

* Gerchberg-Saxton (:func:`~tiwfs.optics.sensors.phase_retrieval.error_reduction`): one in-focus
frame
  receives the whole budget; at most :data:`GS_ITERATIONS` iterations from a flat start.
* Phase diversity (:func:`~tiwfs.optics.sensors.phase_retrieval.phase_diversity`): an in-focus and a
  frame defocused by :data:`DIVERSITY_WAVES` waves PTV, half the budget each; Zernike modes 2
  to 11 fitted first (:data:`DIVERSITY_MODES`), then every pupil pixel.

Both see the frames, the known pupil transmission and (phase diversity) the known defocus;
both stop once the misfit reaches the photon-noise floor (:func:`noise_floor`), beyond which
they would fit the noise.
A retrieval whose final misfit stays above ten times the photon-noise floor is reported as a
failure (stagnation); a wrong answer at the noise floor (the twin of an even wavefront) is not
detectable from the data and is not flagged: the harness's error shows it.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from tiwfs.analysis.comparison.cases import ComparisonCase
from tiwfs.analysis.comparison.sensors import DETECTOR, SensorResult, photon_density, read_out
from tiwfs.optics.pupil.zernike import zernike_basis
from tiwfs.optics.sensors.focal_plane import FocalPlane, defocus_phase, focal_image
from tiwfs.optics.sensors.phase_retrieval import FocalRetrieval, error_reduction, phase_diversity

#: Error-reduction iteration limit.
GS_ITERATIONS = 200
#: Defocus of the diversity frame, waves PTV over the pupil radius.
DIVERSITY_WAVES = 1.0
#: Noll indices of the modal first stage of phase diversity (tip to spherical).
DIVERSITY_MODES = tuple(range(2, 12))
#: L-BFGS iteration limit of each phase-diversity stage.
PD_ITERATIONS = 100


def noise_floor(pixels: int, photons: float) -> float:
    """Expected amplitude misfit of a perfect fit: ``pixels (1/4 + sigma_r^2 / 2) / photons``.

    The square root of a Poisson count of mean ``N`` has a variance of about 1/4, and that of
    a dark pixel with read noise ``sigma_r`` about ``sigma_r^2 / 2`` after clipping at 0.
    """
    return pixels * (0.25 + DETECTOR.read_noise**2 / 2) / photons


def _result(
    retrieval: FocalRetrieval, pixels: int, photons: float, floor: float, frames: int
) -> SensorResult:
    """The sensor result of a retrieval, a stagnation above the noise ``floor`` as its failure."""
    failure = None
    if retrieval.misfit > 10 * floor:
        failure = (
            f"stagnated: misfit {retrieval.misfit:.2g} after {retrieval.iterations} iterations, "
            f"{retrieval.misfit / floor:.0f} x the noise floor"
        )
    notes = (
        f"{frames} frame(s); {retrieval.iterations} iterations, stopped by "
        f"{retrieval.stopping}; misfit {retrieval.misfit:.2g} (noise floor {floor:.2g})"
    )
    return SensorResult(retrieval.phase, pixels, photons, retrieval.seconds, failure, notes)


@dataclass(frozen=True)
class FocalPlaneSensor:
    """Gerchberg-Saxton on one in-focus frame, or phase diversity with a defocused one more.

    Parameters
    ----------
    name : str
        The table row label.
    diversity_waves : float or None
        Defocus of the second frame (waves PTV); None: one in-focus frame, error reduction.
    """

    name: str
    diversity_waves: float | None = None

    def measure(
        self, case: ComparisonCase, photons: float, rng: np.random.Generator
    ) -> SensorResult:
        """The budget shared by the Nyquist-sampled frames; the phase fitted to them."""
        photon_density(case, photons)  # checks the budget
        plane = FocalPlane.nyquist(case.grid.n)
        if self.diversity_waves is None:
            frame = read_out(focal_image(plane, case.amplitude, case.phase), photons, rng)
            floor = noise_floor(plane.pixels, photons)
            retrieval = error_reduction(frame, case.amplitude, plane, GS_ITERATIONS, floor=floor)
            return _result(retrieval, plane.pixels, photons, floor, 1)
        # The pixel-centre radius of the pupil: the defocus and the modes span the pupil.
        x, y = case.grid.mesh()
        radius = float(np.hypot(x, y)[case.support].max())
        known = defocus_phase(case.grid, radius, self.diversity_waves)
        diversities = [np.zeros(case.grid.shape), known]
        frames = [
            read_out(focal_image(plane, case.amplitude, case.phase, d), photons / 2, rng)
            for d in diversities
        ]
        modes = zernike_basis(DIVERSITY_MODES, x, y, radius, case.support)
        floor = noise_floor(2 * plane.pixels, photons)
        retrieval = phase_diversity(
            frames, diversities, case.amplitude, plane, modes, PD_ITERATIONS, floor=floor
        )
        return _result(retrieval, 2 * plane.pixels, photons, floor, 2)


def focal_plane_sensors() -> list[FocalPlaneSensor]:
    """The focal-plane rows: Gerchberg-Saxton, phase diversity at :data:`DIVERSITY_WAVES`."""
    return [
        FocalPlaneSensor("Gerchberg-Saxton"),
        FocalPlaneSensor("phase diversity", DIVERSITY_WAVES),
    ]
