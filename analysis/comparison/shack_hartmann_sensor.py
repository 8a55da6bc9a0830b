"""The Shack-Hartmann row of the comparison: the optics modules behind the Sensor interface.

Simulation: :func:`tiwfs.optics.sensors.shack_hartmann_spots.expose_spots` (the case's field through
the lenslets, read out by the comparison's shared detector).  Reconstruction, which sees the
frame and the known pupil only: a
:class:`~tiwfs.optics.sensors.shack_hartmann_retriever.ShackHartmannRetriever` (centroids,
slopes and a :mod:`tiwfs.optics.sensors.slope_reconstruction` reconstructor), built once per
pupil and wavelength.  The default configuration, and how
it was chosen, is in docs/comparison_shack_hartmann.md:

* 16 x 16 lenslets across the pupil (6 and 8 pupil samples per lenslet on Table 1's 99- and
  129-sample pupils; 208 lenslets lit on the disks, 168 on case 3, 152 on the 18-segment
  pupil);
* spots Nyquist-sampled at the case's wavelength (2 pixels per ``lambda f / d``), 12 x 12
  pixels per lenslet: a linear range of about +-2.2 ``lambda f / d``, which holds the defocus
  ramp's middle (8 waves PTV moves the edge spots by 1.9 ``lambda f / d``);
* lenslets used when lit to half a full lenslet's light; centroids by centre of gravity of
  the pixels above 5 % of the lenslet's peak within 3 pixels of its brightest pixel;
* zonal (Southwell) or modal (Zernike up to radial order ``subapertures // 2``)
  reconstruction.

The photon budget: every photon the main pupil transmits enters the lenslet array, so the
frame receives exactly the budget (``SensorResult.photons``); the sinc^2 wings that fall past
the detector's edge are lost there, as on a real sensor.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field, replace

import numpy as np

from tiwfs.analysis.comparison.cases import ComparisonCase
from tiwfs.analysis.comparison.independent_frames import (
    FINE_LABEL,
    FRAME_PATHS,
    PUPIL_FACTOR,
    fine_pupil,
)
from tiwfs.analysis.comparison.sensors import DETECTOR, SensorResult
from tiwfs.optics.propagation.detector import Detector
from tiwfs.optics.sensors.centroiding import check_centroid_rule
from tiwfs.optics.sensors.shack_hartmann import LensletArray, LensletGeometry
from tiwfs.optics.sensors.shack_hartmann_retriever import RECONSTRUCTORS, ShackHartmannRetriever
from tiwfs.optics.sensors.shack_hartmann_spots import expose_spots

#: Fraction of the used lenslets whose spot may sit past the linear range before the
#: measurement is called a failure (out of dynamic range).
OUT_OF_RANGE_LIMIT = 0.05


@dataclass
class ShackHartmannSensor:
    """A Shack-Hartmann wavefront sensor, designed for each case's wavelength and pupil.

    Parameters
    ----------
    subapertures : int
        Lenslets across the pupil.
    pixels : int
        Detector pixels across one lenslet.
    sampling : float
        Pixels per ``lambda f / d`` at the case's wavelength (2: Nyquist); sets ``f``.
    threshold : float
        Illumination threshold of a partial lenslet (fraction of a full lenslet's light).
    centroid_threshold : float
        Fraction of each lenslet's peak subtracted before the centre of gravity.
    centroid_window : int or None
        Half-width (pixels) of the centroid window around each lenslet's brightest pixel;
        None uses the lenslet's whole footprint.
    reconstructor : {"zonal", "modal"}
        Southwell least squares, or Zernike modes up to ``radial_order``.
    radial_order : int or None
        Highest Zernike radial order of the modal reconstruction (None: ``subapertures // 2``).
    detector : Detector
        The read-out (the comparison's shared :data:`~tiwfs.analysis.comparison.sensors.DETECTOR`).
    frames : {"model", "fine"}
        Who draws the spots: the case's samples through the lenslets, or the
        :func:`~tiwfs.analysis.comparison.independent_frames.fine_pupil` of the case (binary
        edges from the aperture's geometry on a 3x finer grid) through the same lenslets.
    """

    subapertures: int = 16
    pixels: int = 12
    sampling: float = 2.0
    threshold: float = 0.5
    centroid_threshold: float = 0.05
    centroid_window: int | None = 3
    reconstructor: str = "zonal"
    radial_order: int | None = None
    detector: Detector = DETECTOR
    frames: str = "model"
    _built: dict = field(default_factory=dict, init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        if self.reconstructor not in RECONSTRUCTORS:
            raise ValueError(
                f"reconstructor must be one of {', '.join(RECONSTRUCTORS)}, "
                f"got {self.reconstructor!r}"
            )
        if self.radial_order is None:
            self.radial_order = self.subapertures // 2
        # Check the design now (any wavelength will do) rather than at the first case.
        LensletArray.designed(
            self.subapertures, self.pixels, 1e-6, self.sampling, threshold=self.threshold
        )
        check_centroid_rule(self.centroid_threshold, self.centroid_window, self.pixels, "_")
        if self.frames not in FRAME_PATHS:
            raise ValueError(f"frames must be one of {FRAME_PATHS}, got {self.frames!r}")

    @property
    def name(self) -> str:
        """Table row label, e.g. ``Shack-Hartmann 16x16 zonal``."""
        n = self.subapertures
        label = FINE_LABEL if self.frames == "fine" else ""
        return f"Shack-Hartmann {n}x{n} {self.reconstructor}{label}"

    def retriever(self, case: ComparisonCase) -> ShackHartmannRetriever:
        """The sensor for ``case``'s wavelength and pupil (built once per pupil and
        wavelength: the instrument's set-up, not timed per frame)."""
        key = (case.wavelength, case.grid, case.amplitude.tobytes())
        if key not in self._built:
            array = LensletArray.designed(
                self.subapertures, self.pixels, case.wavelength, self.sampling,
                threshold=self.threshold,
            )  # fmt: skip
            retriever = ShackHartmannRetriever(
                array, case.grid, case.amplitude, case.wavelength,
                reconstructor=self.reconstructor, radial_order=self.radial_order,
                centroid_threshold=self.centroid_threshold, centroid_window=self.centroid_window,
            )  # fmt: skip
            self._built = {key: retriever}  # one case at a time: keep the last
        return self._built[key]

    def measure(
        self, case: ComparisonCase, photons: float, rng: np.random.Generator
    ) -> SensorResult:
        """One frame of ``case`` with ``photons`` through the main pupil, and its wavefront."""
        if not (math.isfinite(photons) and photons > 0):
            raise ValueError(f"photons must be a finite number > 0, got {photons!r}")
        retriever = self.retriever(case)
        geometry = retriever.geometry
        exposure = expose_spots(
            *self._simulated(case), case.wavelength, photons, self.detector, rng
        )  # simulation
        start = time.perf_counter()
        electrons = self.detector.to_electrons(exposure.data)
        electrons -= self.detector.dark_current * self.detector.exposure
        try:
            measured = retriever.retrieve(electrons)
        except ValueError as error:  # a dark frame
            used, phase, failure, name = 0, None, str(error), retriever.solver.name
        else:
            run = measured.computed
            used, phase, name = run["lenslets_used"], measured.phase, run["reconstructor"]
            failure = self.out_of_range(retriever, run["out_of_range"], used)
        seconds = time.perf_counter() - start
        return SensorResult(
            phase=phase,
            pixels=geometry.array.detector_pixels,
            photons=float(photons),
            seconds=seconds,
            failure=failure,
            notes=(
                f"{used} of {int(geometry.valid.sum())} lenslets used; "
                f"{name}; {geometry.nyquist_note(case.wavelength)}"
                + ("; saturated pixels" if exposure.any_saturated else "")
            ),
        )

    def _simulated(self, case: ComparisonCase) -> tuple[LensletGeometry, np.ndarray]:
        """The lenslets and the phase (rad) the spots are drawn from (see ``frames``)."""
        geometry = self.retriever(case).geometry
        if self.frames == "model":
            return geometry, case.phase
        key = ("fine", case.name, case.wavelength)
        if key not in self._built:
            pupil = fine_pupil(case)
            # The same lenslets at the same places, on the fine pupil's samples.
            fine = replace(geometry.refined(PUPIL_FACTOR), amplitude=pupil.amplitude)
            self._built[key] = (fine, 2 * math.pi * pupil.opd / case.wavelength)
        return self._built[key]

    def out_of_range(self, retriever: ShackHartmannRetriever, beyond: int, used: int) -> str | None:
        """A sentence when more than :data:`OUT_OF_RANGE_LIMIT` of the ``used`` spots
        (``beyond`` of them) sit past the linear range (out of dynamic range), else None."""
        if beyond > OUT_OF_RANGE_LIMIT * used:
            limit = retriever.linear_range / self.sampling
            return (
                f"out of dynamic range: {beyond} of {used} spots lie "
                f"past +-{limit:.3g} lambda f/d of their lenslet's centre"
            )
        return None
