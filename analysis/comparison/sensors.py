"""The one interface every compared sensor implements, and the detector and photons they share.

A sensor is anything with a ``name`` and ``measure(case, photons, rng) -> SensorResult``.
Inside ``measure`` the simulation (the case's field to frames, read out by :data:`DETECTOR`)
and the reconstruction (frames and the known pupil geometry to a phase map) are separate
functions of the optics modules; the reconstruction never sees ``case.phase``.

The photon budget
-----------------
``photons`` is the number of photons the main pupil transmits during the measurement (its
transmitted area :attr:`ComparisonCase.transmitted_area`, ``pi R^2`` for a clear disk), whatever
the sensor does with them: a sensor with several frames shares them among its frames, a
two-wavelength sensor between its wavelengths.  A sensor that collects light through extra
area (the tiwfs reference hole, ``pi r^2``) receives that area's light at the same photon
density (:func:`photon_density`) on top of the budget, and says so in ``SensorResult.photons``
(the photons its frames received in total); docs/comparison.md states it and
tests/analysis/comparison/test_photon_budget.py checks it for every sensor.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Protocol

import numpy as np

from tiwfs.analysis.comparison.cases import ComparisonCase
from tiwfs.optics.propagation.detector import Detector
from tiwfs.optics.pupil.sampling import require_positive

#: The detector every sensor reads its frames out with: QE 1, 1 e- RMS read noise per pixel
#: per frame, photon noise, no dark current, no pixel MTF, no ADC.  It has no full well: a
#: real sensor would split a bright exposure into unsaturated reads, which 1 e- of read noise
#: per read hardly changes at the photon counts compared.
DETECTOR = Detector(
    quantum_efficiency=1.0,
    read_noise=1.0,
    dark_current=0.0,
    exposure=1.0,
    full_well=math.inf,
    gain=1.0,
    adc_bits=None,
    pixel_mtf=False,
    shot_noise=True,
)


@dataclass(frozen=True)
class SensorResult:
    """What one measurement of one case gave.

    Attributes
    ----------
    phase : ndarray or None
        Retrieved wavefront, radians at ``case.wavelength`` on ``case.grid``, NaN outside the
        support it covers; None when the sensor failed to give a map.
    pixels : int
        Detector pixels read, all frames together.
    photons : float
        Photons this sensor's frames received in total (the budget, plus any extra
        collecting area's share).
    seconds : float
        Reconstruction compute time per measurement (wall clock, s), simulation excluded.
    failure : str or None
        A sentence when the sensor failed (e.g. ``"did not converge"``), None otherwise.
    notes : str
        Iterations, the stopping rule met, the settings used, ...
    method : str or None
        The tiwfs retrieval method that made the map (a deconvolving sensor's fallback
        returns the plain one); None for the other sensors.
    fell_back : bool
        True when a deconvolving tiwfs sensor's guard returned the plain map instead.
    requested_method : str or None
        The tiwfs retrieval method asked for (where a map was made, it differs from
        ``method`` exactly when the retrieval fell back; a refused frame's row has it with
        ``method`` None); None for the other sensors.
    reference_model, reference_kernel : str or None
        A deconvolving tiwfs sensor's model of the instrument and where its reference disk came
        from (``Acceptance.reference_model`` and ``.kernel``: what ``tiwfs retrieve --json``
        records as ``guard.reference_model`` and ``guard.reference_kernel``), also when it fell
        back; None for the plain methods and the other sensors.
    interior : str or None
        What made a deconvolving tiwfs sensor's map inside ``R - r``
        (``Acceptance.interior``: ``"smooth-phase inversion"``, ``"deconvolved"`` or, where it
        fell back, ``"none: plain map"``); None for the plain methods and the other sensors.
    apodization : float or None
        The Tukey fraction a tiwfs retrieval tapered the frame by (``Retrieval.apodization``);
        None for the other sensors.
    """

    phase: np.ndarray | None
    pixels: int
    photons: float
    seconds: float
    failure: str | None
    notes: str = ""
    method: str | None = None
    fell_back: bool = False
    requested_method: str | None = None
    reference_model: str | None = None
    reference_kernel: str | None = None
    interior: str | None = None
    apodization: float | None = None


class Sensor(Protocol):
    """A wavefront sensor of the comparison."""

    name: str  # the table row label

    def measure(
        self, case: ComparisonCase, photons: float, rng: np.random.Generator
    ) -> SensorResult:
        """Simulate the frames of ``case`` receiving ``photons`` and reconstruct its phase."""
        ...  # pragma: no cover - protocol


def photon_density(case: ComparisonCase, photons: float) -> float:
    """Photons per square metre of pupil when the main pupil transmits ``photons`` in all.

    Raises
    ------
    ValueError
        If ``photons`` is not a finite positive number.
    """
    require_positive(photons=photons)
    return photons / case.transmitted_area


def read_out(image: np.ndarray, photons: float, rng: np.random.Generator) -> np.ndarray:
    """One frame of :data:`DETECTOR`: the noiseless ``image`` receiving ``photons``, in e-."""
    return DETECTOR.to_electrons(DETECTOR.expose(image, photons, rng).data)
