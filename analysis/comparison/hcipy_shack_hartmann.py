r"""A reference Shack-Hartmann row: HCIPy's own optics and estimator (optional: needs HCIPy).

The frames of :class:`HcipyShackHartmannSensor` are drawn by HCIPy (0.7): its
``MicroLensArray`` (a quadratic phase ``-r^2 / (2 f)`` per lenslet) and
``ShackHartmannWavefrontSensorOptics`` (a Fresnel propagation of the whole field over ``f``,
whose detector is HCIPy's input grid), on a pupil grid of HCIPy's making
(``make_pupil_grid``: ``N n_w`` samples across the lenslet array, pixel centres at half
pixels, unrelated to the case's grid); the case's wavefront is interpolated onto it by
:func:`~tiwfs.analysis.comparison.independent_frames.interpolated_opd` and its aperture
sampled with grey edges (4 x 4 points per HCIPy pixel).  The spot offsets are HCIPy's
``ShackHartmannWavefrontSensorEstimator`` (the plain centre of gravity over each lenslet's
pixels, no threshold and no window) and the slopes, offset over ``f``, go through the same
zonal reconstructor as the Shack-Hartmann row (the lenslets are those of
:class:`~tiwfs.analysis.comparison.shack_hartmann_sensor.ShackHartmannSensor`, placed at the
same centres): the row differs from ours in the optics and the centroids, not in the solve.
It reads out with the comparison's detector and receives the budget, like the other rows.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field

import numpy as np

from tiwfs.analysis.comparison.cases import ComparisonCase
from tiwfs.analysis.comparison.independent_frames import interpolated_opd
from tiwfs.analysis.comparison.sensors import SensorResult, photon_density, read_out
from tiwfs.analysis.comparison.shack_hartmann_sensor import ShackHartmannSensor
from tiwfs.optics.pupil.apertures import transmission
from tiwfs.optics.sensors.centroiding import Slopes

#: Points per HCIPy pixel, per axis, averaged into the aperture's grey edge.
EDGE_OVERSAMPLE = 4


def hcipy_available() -> bool:
    """Whether HCIPy imports (it is an optional test extra)."""
    try:
        import hcipy  # noqa: F401
    except ImportError:
        return False
    return True


@dataclass
class HcipyShackHartmannSensor:
    """Shack-Hartmann frames and centroids by HCIPy, reconstructed by our zonal solver.

    Parameters
    ----------
    design : ShackHartmannSensor
        The lenslets (count, pixels, spot sampling, illumination threshold) and the zonal
        reconstructor, as in the Shack-Hartmann row.
    """

    design: ShackHartmannSensor = field(default_factory=ShackHartmannSensor)
    _built: dict = field(default_factory=dict, init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        if self.design.reconstructor != "zonal" or self.design.frames != "model":
            raise ValueError("the HCIPy row reuses a zonal, model-frame ShackHartmannSensor")

    @property
    def name(self) -> str:
        """Table row label."""
        n = self.design.subapertures
        return f"Shack-Hartmann {n}x{n} zonal [HCIPy optics + estimator]"

    def _set_up(self, case: ComparisonCase) -> dict:
        """HCIPy's optics, estimator and input field of ``case`` (once per case)."""
        if case.name in self._built:
            return self._built[case.name]
        import hcipy

        retriever = self.design.retriever(case)
        geometry = retriever.geometry
        count, pixels = geometry.array.subapertures, geometry.array.pixels
        samples = count * pixels
        grid = hcipy.make_pupil_grid(samples, count * geometry.size).shifted(
            np.array(geometry.centre)
        )
        pixel = count * geometry.size / samples
        # f so that the spots have the design's pixels per lambda f / d at this pupil scale.
        focal = self.design.sampling * geometry.size * pixel / case.wavelength
        cx, cy = geometry.centres
        lenslets = hcipy.CartesianGrid(hcipy.SeparatedCoords((cx, cy)))
        mla = hcipy.MicroLensArray(grid, lenslets, focal)
        optics = hcipy.ShackHartmannWavefrontSensorOptics(grid, mla)
        estimator = hcipy.ShackHartmannWavefrontSensorEstimator(
            mla.mla_grid, mla.mla_index, geometry.valid.ravel()
        )
        x, y = np.asarray(grid.x), np.asarray(grid.y)
        amplitude = transmission(case.aperture, x, y, pixel, EDGE_OVERSAMPLE)
        phase = 2 * math.pi * interpolated_opd(case, x, y) / case.wavelength
        wavefront = hcipy.Wavefront(
            hcipy.Field(amplitude * np.exp(1j * phase), grid), case.wavelength
        )
        image = np.asarray(optics.forward(wavefront).power).reshape(samples, samples)  # [y, x]
        built = dict(
            hcipy=hcipy, retriever=retriever, grid=grid, estimator=estimator, image=image,
            focal=focal, pixel=pixel,
        )  # fmt: skip
        self._built = {case.name: built}  # one case at a time
        return built

    def measure(
        self, case: ComparisonCase, photons: float, rng: np.random.Generator
    ) -> SensorResult:
        """HCIPy's frame of ``case`` read out with ``photons``; HCIPy's centroids; our solve."""
        photon_density(case, photons)  # checks the budget
        built = self._set_up(case)
        hcipy, retriever = built["hcipy"], built["retriever"]
        geometry = retriever.geometry
        electrons = read_out(built["image"], photons, rng)
        start = time.perf_counter()
        offsets = built["estimator"].estimate([hcipy.Field(electrons.ravel(), built["grid"])])
        valid = geometry.valid
        slopes = [np.full(valid.shape, np.nan) for _ in range(2)]
        for axis in range(2):  # HCIPy's offsets are metres at the detector: over f, slopes
            slopes[axis][valid] = np.asarray(offsets[axis]) / built["focal"]
        used = valid & np.isfinite(slopes[0]) & np.isfinite(slopes[1])
        phase, failure = None, "no lenslet received light"
        if used.any():
            phase = retriever.solver.opd(Slopes(*slopes, used)) * (2 * math.pi / case.wavelength)
            spots = np.maximum(np.abs(slopes[0]), np.abs(slopes[1]))[used] * built["focal"]
            beyond = int(np.count_nonzero(spots / built["pixel"] > retriever.linear_range))
            failure = self.design.out_of_range(retriever, beyond, int(used.sum()))
        seconds = time.perf_counter() - start
        notes = (
            f"{int(used.sum())} of {int(valid.sum())} lenslets used; HCIPy {hcipy.__version__} "
            f"MicroLensArray + Fresnel over f, ShackHartmannWavefrontSensorEstimator; "
            f"{retriever.solver.name}"
        )
        pixels = geometry.array.detector_pixels
        return SensorResult(phase, pixels, float(photons), seconds, failure, notes)
