r"""The Shack-Hartmann wavefront sensor: built once from its lenslets, a frame in, a map out.

:class:`ShackHartmannRetriever` holds what the instrument knows (the lenslet array, the pupil
grid and transmission it is registered on, the wavelength, the centroid rule and the
reconstructor) and turns a calibrated detector frame into a
:class:`~tiwfs.optics.sensors.sensor_map.SensorMap`:

1. spot offsets by the thresholded, windowed centre of gravity
   (:func:`~tiwfs.optics.sensors.centroiding.centroid_offsets`);
2. pupil slopes ``s = Delta / (f M)`` of the lit lenslets
   (:func:`~tiwfs.optics.sensors.centroiding.slopes_from_offsets`);
3. the OPD by zonal (Southwell) or modal (Zernike) least squares
   (:mod:`~tiwfs.optics.sensors.slope_reconstruction`), whose matrices are built here once.

The centre of gravity stays linear to about ``q`` pixels (one ``lambda f / d``) short of the
lenslet's edge, ``n_w / 2 - q`` pixels from its axis (measured: +-2.2 of +-3 ``lambda f / d``
for 12 Nyquist pixels); the map records how many spots lie past that (``out_of_range``), which
a caller may treat as a failure.  Nothing here simulates (tests/test_dependencies.py).
"""

from __future__ import annotations

import math

import numpy as np

from tiwfs.optics.pupil.grid import PupilGrid
from tiwfs.optics.sensors.centroiding import (
    centroid_offsets,
    check_centroid_rule,
    slopes_from_offsets,
)
from tiwfs.optics.sensors.sensor_map import SensorMap, frame_data
from tiwfs.optics.sensors.shack_hartmann import LensletArray, LensletGeometry
from tiwfs.optics.sensors.slope_reconstruction import SouthwellReconstructor, ZernikeReconstructor

#: The reconstructor names :class:`ShackHartmannRetriever` accepts.
RECONSTRUCTORS = ("zonal", "modal")


class ShackHartmannRetriever:
    """A Shack-Hartmann sensor's reconstruction for one lenslet array on one pupil.

    Parameters
    ----------
    array : LensletArray
        The lenslets and their detector pixels.
    grid : PupilGrid
        The pupil grid the map is returned on.
    amplitude : ndarray, shape (n, n)
        The known pupil transmission on ``grid`` (registers the lenslets, weighs the modes).
    wavelength : float
        Wavelength (m).
    reconstructor : {"zonal", "modal"}
        Southwell least squares, or Zernike modes up to ``radial_order``.
    radial_order : int, optional
        Highest Zernike radial order of the modal reconstruction (default
        ``subapertures // 2``).
    centroid_threshold : float
        Fraction of each lenslet's peak subtracted before the centre of gravity, in ``[0, 1)``.
    centroid_window : int or None
        Half-width (pixels) of the window around each lenslet's brightest pixel; None uses
        all of the lenslet's pixels.

    Attributes
    ----------
    geometry : LensletGeometry
        The lenslets registered on the pupil (which are lit enough to use).
    solver : SouthwellReconstructor or ZernikeReconstructor
    linear_range : float
        Spot offset (pixels from the lenslet's axis) up to which the centroid is linear.
    """

    def __init__(
        self,
        array: LensletArray,
        grid: PupilGrid,
        amplitude: np.ndarray,
        wavelength: float,
        *,
        reconstructor: str = "zonal",
        radial_order: int | None = None,
        centroid_threshold: float = 0.05,
        centroid_window: int | None = None,
    ) -> None:
        if reconstructor not in RECONSTRUCTORS:
            raise ValueError(
                f"reconstructor must be one of {', '.join(RECONSTRUCTORS)}, got {reconstructor!r}"
            )
        if not (np.isfinite(wavelength) and wavelength > 0):
            raise ValueError(f"wavelength must be a finite number > 0, got {wavelength!r}")
        check_centroid_rule(centroid_threshold, centroid_window, array.pixels)
        self.geometry = LensletGeometry.on(array, grid, amplitude)
        if reconstructor == "zonal":
            self.solver = SouthwellReconstructor(self.geometry)
        else:
            order = array.subapertures // 2 if radial_order is None else radial_order
            self.solver = ZernikeReconstructor(self.geometry, order)
        self.wavelength = float(wavelength)
        self.method = f"Shack-Hartmann {reconstructor}"
        self.centroid_threshold, self.centroid_window = centroid_threshold, centroid_window
        self.linear_range = array.pixels / 2 - array.spot_sampling(wavelength)

    def retrieve(self, frame: object) -> SensorMap:
        """The wavefront of one frame.

        Parameters
        ----------
        frame : ndarray or object with ``.data``, shape (N n_w, N n_w)
            The calibrated frame in electrons (bias, gain and dark charge removed).

        Returns
        -------
        SensorMap
            ``computed`` holds ``lenslets_used`` and ``lenslets_valid`` (lit enough by the
            known pupil), ``out_of_range`` (used spots past :attr:`linear_range`),
            ``reconstructor`` (its name) and ``slopes`` (the
            :class:`~tiwfs.optics.sensors.centroiding.Slopes`).

        Raises
        ------
        ValueError
            If the frame's shape is not the lenslet detector's, or no lenslet has light above
            the centroid threshold.
        """
        electrons = frame_data(frame)
        dx, dy = centroid_offsets(
            self.geometry, electrons, self.centroid_threshold, self.centroid_window
        )
        slopes = slopes_from_offsets(self.geometry, dx, dy)
        if not slopes.used.any():
            raise ValueError("no lenslet received light above the centroid threshold")
        beyond = slopes.used & (np.maximum(np.abs(dx), np.abs(dy)) > self.linear_range)
        computed = {
            "lenslets_used": int(slopes.used.sum()),
            "lenslets_valid": int(self.geometry.valid.sum()),
            "out_of_range": int(beyond.sum()),
            "reconstructor": self.solver.name,
            "slopes": slopes,
        }
        support = self.geometry.amplitude > 0
        return SensorMap.on_grid(
            self.solver.opd(slopes) * (2 * math.pi / self.wavelength),
            self.geometry.grid,
            support,
            self.wavelength,
            self.method,
            computed,
        )
