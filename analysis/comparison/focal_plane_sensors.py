"""The focal-plane rows of the comparison: Gerchberg-Saxton and phase diversity.

Configuration: the case's pupil map zero-padded to the smallest fast FFT size at least twice
the grid (:meth:`~tiwfs.optics.sensors.focal_plane.FocalPlane.nyquist`: 270 x 270 for 134-pixel
grids, Nyquist-sampled images, no aliasing of the intensity); every focal pixel is read.

* Gerchberg-Saxton (:class:`~tiwfs.optics.sensors.focal_plane_retriever.
  GerchbergSaxtonRetriever`): one in-focus frame receives the whole budget; at most
  :data:`GS_ITERATIONS` iterations from a flat start.
* Phase diversity (:class:`~tiwfs.optics.sensors.focal_plane_retriever.
  PhaseDiversityRetriever`): an in-focus and a frame defocused by :data:`DIVERSITY_WAVES`
  waves PTV, half the budget each; Zernike modes 2 to 11 fitted first
  (:data:`~tiwfs.optics.sensors.focal_plane_retriever.DIVERSITY_MODES`), then every pupil pixel.

Both are built from the known pupil transmission, the wavelength, the focal sampling and (phase
diversity) the known defocus, and see the frames only; both stop once the misfit reaches the
photon-noise floor (:func:`~tiwfs.optics.sensors.focal_plane_retriever.noise_floor` with the
detector's read noise and the budget), beyond which they would fit the noise.
A retrieval whose final misfit stays above ten times the photon-noise floor is reported as a
failure (stagnation); a wrong answer at the noise floor (the twin of an even wavefront) is not
detectable from the data and is not flagged: the harness's error shows it.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from tiwfs.analysis.comparison.cases import ComparisonCase
from tiwfs.analysis.comparison.independent_frames import FRAME_PATHS, fine_focal_image
from tiwfs.analysis.comparison.sensors import DETECTOR, SensorResult, photon_density, read_out
from tiwfs.optics.sensors.focal_plane import FocalPlane, focal_image
from tiwfs.optics.sensors.focal_plane_retriever import (
    DIVERSITY_MODES,
    GerchbergSaxtonRetriever,
    PhaseDiversityRetriever,
    support_radius,
)
from tiwfs.optics.sensors.sensor_map import SensorMap

#: Error-reduction iteration limit.
GS_ITERATIONS = 200
#: Defocus of the diversity frame, waves PTV over the pupil radius.
DIVERSITY_WAVES = 1.0
#: L-BFGS iteration limit of each phase-diversity stage.
PD_ITERATIONS = 100


def _result(measured: SensorMap, pixels: int, photons: float, seconds: float) -> SensorResult:
    """The sensor result of a retrieval, a stagnation above the noise floor as its failure."""
    run = measured.computed
    floor, misfit, iterations = run["noise_floor"], run["misfit"], run["iterations"]
    failure = None
    if misfit > 10 * floor:
        failure = (
            f"stagnated: misfit {misfit:.2g} after {iterations} iterations, "
            f"{misfit / floor:.0f} x the noise floor"
        )
    notes = (
        f"{run['frames']} frame(s); {iterations} iterations, stopped by "
        f"{run['stopping']}; misfit {misfit:.2g} (noise floor {floor:.2g})"
    )
    return SensorResult(measured.phase, pixels, photons, seconds, failure, notes)


@dataclass(frozen=True)
class FocalPlaneSensor:
    """Gerchberg-Saxton on one in-focus frame, or phase diversity with a defocused one more.

    Parameters
    ----------
    name : str
        The table row label.
    diversity_waves : float or None
        Defocus of the second frame (waves PTV); None: one in-focus frame, error reduction.
    frames : {"model", "fine"}
        Who draws the frames: the retriever's own transform of the case's samples, or
        :func:`~tiwfs.analysis.comparison.independent_frames.fine_focal_image`.
    """

    name: str
    diversity_waves: float | None = None
    frames: str = "model"

    def __post_init__(self) -> None:
        if self.frames not in FRAME_PATHS:
            raise ValueError(f"frames must be one of {FRAME_PATHS}, got {self.frames!r}")

    def image(self, case: ComparisonCase, plane: FocalPlane, diversity: np.ndarray) -> np.ndarray:
        """The noiseless frame of ``case`` with the known ``diversity`` (radians on the case
        grid): the retriever's own model, or the independent path's (module text)."""
        if self.frames == "model":
            return focal_image(plane, case.amplitude, case.phase, diversity)
        if self.diversity_waves is None or not diversity.any():
            return fine_focal_image(case, plane)
        radius = support_radius(case.grid, case.support)
        return fine_focal_image(case, plane, (radius, self.diversity_waves))

    def retriever(self, case: ComparisonCase) -> GerchbergSaxtonRetriever | PhaseDiversityRetriever:
        """The sensor built from what the instrument knows of ``case``: its pupil, wavelength,
        Nyquist focal sampling, the known defocus and the detector's read noise."""
        known = (case.grid, case.amplitude, case.wavelength)
        if self.diversity_waves is None:
            return GerchbergSaxtonRetriever(
                *known, max_iterations=GS_ITERATIONS, read_noise=DETECTOR.read_noise
            )
        return PhaseDiversityRetriever.defocused(
            *known,
            self.diversity_waves,
            DIVERSITY_MODES,
            max_iterations=PD_ITERATIONS,
            read_noise=DETECTOR.read_noise,
        )

    def measure(
        self, case: ComparisonCase, photons: float, rng: np.random.Generator
    ) -> SensorResult:
        """The budget shared by the Nyquist-sampled frames; the phase fitted to them."""
        photon_density(case, photons)  # checks the budget
        retriever = self.retriever(case)
        plane = retriever.plane
        if self.diversity_waves is None:
            frame = read_out(self.image(case, plane, np.zeros(case.grid.shape)), photons, rng)
            measured = retriever.retrieve(frame, photons)
            return _result(measured, plane.pixels, photons, measured.computed["seconds"])
        frames = [
            read_out(self.image(case, plane, d), photons / 2, rng) for d in retriever.diversities
        ]
        measured = retriever.retrieve(frames, photons)
        return _result(measured, 2 * plane.pixels, photons, measured.computed["seconds"])


def focal_plane_sensors() -> list[FocalPlaneSensor]:
    """The focal-plane rows: Gerchberg-Saxton, phase diversity at :data:`DIVERSITY_WAVES`."""
    return [
        FocalPlaneSensor("Gerchberg-Saxton"),
        FocalPlaneSensor("phase diversity", DIVERSITY_WAVES),
    ]
