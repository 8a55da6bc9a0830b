"""What every sensor of :mod:`tiwfs.optics.sensors` returns: a WFE map and what it computed.

The same shape as the crossed-OTF :class:`~tiwfs.optics.retrieval.retriever.Retrieval`: the
wavefront error in metres on the sensor's own pupil grid (:attr:`SensorMap.wfe`, NaN outside
its mask), the mask, the pupil coordinates of the map's columns and rows, the wavelength, the
method's name, plus what the reconstruction computed (iterations and stopping rule, lenslets
used, ...), so that a caller can tell how the map came about without re-running it.

The map is held as the phase at the sensor's wavelength (:attr:`SensorMap.phase`, radians),
which is what the focal-plane retrievals compute: a caller that works in radians (the
comparison's scores) then gets their numbers to the last bit, and ``wfe`` is its conversion.

A sensor's input is its measured frame(s): an array, or any container with the array in
``.data`` (a :class:`~tiwfs.optics.io.frame.Frame`, a detector
:class:`~tiwfs.optics.propagation.detector.Exposure`); :func:`frame_data` reads either.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field

import numpy as np

from tiwfs.optics.io.frame import check_finite_image
from tiwfs.optics.pupil.grid import PupilGrid


@dataclass(frozen=True)
class SensorMap:
    """A wavefront map measured by a sensor.

    Attributes
    ----------
    phase : ndarray, shape (n, n)
        The wavefront error as a phase (radians at ``wavelength``), NaN outside ``mask``;
        :attr:`wfe` is the same in metres.  Pistons are not measured: the focal-plane maps
        have none over the mask, the Shack-Hartmann zonal map none at the lenslet centres.
    mask : ndarray of bool, shape (n, n)
        The pupil samples the map covers.
    x, y : ndarray, shape (n,)
        Pupil coordinates (m) of the map columns and rows.
    wavelength : float
        Wavelength (m) the sensor measured at.
    method : str
        The reconstruction, e.g. ``"Gerchberg-Saxton"`` or ``"Shack-Hartmann zonal"``.
    computed : mapping
        What the reconstruction computed and decided (keys named by each sensor's docstring).
    """

    phase: np.ndarray
    mask: np.ndarray
    x: np.ndarray
    y: np.ndarray
    wavelength: float
    method: str
    computed: Mapping[str, object] = field(default_factory=dict)

    @classmethod
    def on_grid(
        cls,
        phase: np.ndarray,
        grid: PupilGrid,
        mask: np.ndarray,
        wavelength: float,
        method: str,
        computed: Mapping[str, object],
    ) -> SensorMap:
        """The map of ``phase`` (radians) on ``grid`` (its coordinates), NaN outside ``mask``."""
        axis = grid.axis()
        phase = np.where(mask, phase, np.nan)
        return cls(phase, mask, axis, axis.copy(), wavelength, method, dict(computed))

    @property
    def wfe(self) -> np.ndarray:
        """The wavefront error in metres (NaN outside the mask)."""
        return self.phase * (self.wavelength / (2 * math.pi))

    @property
    def pixel(self) -> float:
        """Map pixel in metres."""
        return float(self.x[1] - self.x[0])


def frame_data(frame: object, name: str = "frame") -> np.ndarray:
    """The 2-D array of ``frame`` (an array, or a container holding it as ``.data``) as float.

    Raises
    ------
    ValueError
        Naming ``name``, if it is not a 2-D array of finite numbers.
    """
    if not isinstance(frame, np.ndarray) and hasattr(frame, "data"):
        frame = frame.data
    data = np.asarray(frame, dtype=float)
    check_finite_image(data, name)
    return data
