"""Cross-check of the tiwfs Shack-Hartmann spots against HCIPy's (a script, optional extra).

Run from the repository root (HCIPy is optional: ``pip install -e '.[hcipy]'``)::

    .venv/bin/python benchmarks/bench_shack_hartmann.py

One square lenslet array, 16 x 16 lenslets of 150 um over a 256-sample circular pupil,
16 x 16 pixels per lenslet, spots sampled at 2 pixels per ``lambda f / d`` (``lambda`` =
1 um), built twice:

* HCIPy 0.7: ``MicroLensArray`` (a quadratic phase per lenslet, lenslet centres given) and
  ``ShackHartmannWavefrontSensorOptics`` (a Fresnel propagation over ``f`` of the whole
  field, whose detector is the input grid);
* tiwfs: ``LensletGeometry`` and ``spot_windows`` / ``detector_image`` (a Fraunhofer
  transform per lenslet on a guarded window).

Both frames are reduced by the same centroid rule, twice: the plain centre of gravity over
each lenslet's pixels (HCIPy's ``ShackHartmannWavefrontSensorEstimator`` rule, through
tiwfs's ``centroid_offsets`` with no threshold and no window), and the comparison's
thresholded, windowed one; each is compared with the first-order truth ``f M <dW/dx>`` on the
fully lit lenslets, for three tilts and a 2-wave defocus.  Timings are printed, never
asserted.  Exit status 1 if the two simulations disagree by more than 0.02 ``lambda f / d`` on
a full lenslet under the comparison's centroider, 2 if HCIPy is not importable.
"""

from __future__ import annotations

import sys
import time

import numpy as np

from tiwfs.optics.pupil.grid import PupilGrid
from tiwfs.optics.sensors.centroiding import centroid_offsets
from tiwfs.optics.sensors.shack_hartmann import LensletArray, LensletGeometry
from tiwfs.optics.sensors.shack_hartmann_spots import detector_image, spot_windows

WAVELENGTH = 1e-6
LENSLETS = 16
PITCH = 150e-6
PIXELS = 16  # per lenslet: HCIPy's detector is its input grid, 256 samples across
SAMPLES = LENSLETS * PIXELS
DIAMETER = 0.5  # telescope pupil (tiwfs side); HCIPy works at the lenslet plane
LIMIT = 0.02  # lambda f / d


def hcipy_frame(hcipy, array: LensletArray, phase: np.ndarray) -> np.ndarray:
    """HCIPy's Shack-Hartmann image of ``phase`` (on the 256 x 256 lenslet-plane samples)."""
    span = LENSLETS * PITCH
    grid = hcipy.make_pupil_grid(SAMPLES, span)
    centres = (np.arange(LENSLETS) + 0.5) * PITCH - span / 2
    lenslets = hcipy.CartesianGrid(hcipy.SeparatedCoords((centres, centres)))
    mla = hcipy.MicroLensArray(grid, lenslets, array.focal_length)
    optics = hcipy.ShackHartmannWavefrontSensorOptics(grid, mla)
    aperture = hcipy.make_circular_aperture(span)(grid)
    field = hcipy.Field(aperture * np.exp(1j * phase.ravel()), grid)
    image = optics.forward(hcipy.Wavefront(field, WAVELENGTH)).power
    return np.asarray(image).reshape(SAMPLES, SAMPLES)


#: The two centroid rules compared (``centroid_offsets`` keywords); the check is on the second.
CENTROIDERS = {
    "plain centre of gravity over the lenslet's pixels (HCIPy's estimator), max error in "
    "lambda f/d": dict(threshold=0.0),
    "the comparison's centroider (5 % threshold, 7 x 7 window), max error in lambda f/d": dict(
        threshold=0.05, window=3
    ),
}
CHECKED = list(CENTROIDERS)[1]


def _largest(first, second, full: np.ndarray) -> float:
    """Largest x or y difference between two pairs of centroid maps on the full lenslets."""
    dx, dy = (np.abs(a - b) for a, b in zip(first, second, strict=True))
    return float(np.max(np.maximum(dx, dy)[full]))


def main() -> int:
    try:
        import hcipy
    except ImportError:
        print("HCIPy is not installed: pip install -e '.[hcipy]'")
        return 2
    # Pixel centres at half-integers, as HCIPy's make_pupil_grid.
    grid = PupilGrid(SAMPLES, DIAMETER / SAMPLES, origin=(SAMPLES - 1) / 2)
    x, y = grid.mesh()
    amplitude = (np.hypot(x, y) <= DIAMETER / 2).astype(float)
    array = LensletArray.designed(LENSLETS, PIXELS, WAVELENGTH, sampling=2.0, pitch=PITCH)
    geometry = LensletGeometry.on(array, grid, amplitude)
    full = geometry.illumination > 1 - 1e-9
    unit = WAVELENGTH / geometry.size  # pupil slope of one lambda f / d
    curvature = 2 * WAVELENGTH / (DIAMETER / 2) ** 2
    cases = {
        "tilt 0.3 x": (0.3 * unit * x, (0.3, 0.0)),
        "tilt 0.7 x + 0.4 y": (unit * (0.7 * x + 0.4 * y), (0.7, 0.4)),
        "tilt 1.3 y": (1.3 * unit * y, (0.0, 1.3)),
        "defocus 2 waves": (curvature * (x**2 + y**2), None),
    }
    cx, cy = geometry.centres
    frames = {}
    timings = {"tiwfs": [], "HCIPy": []}
    for name, (opd, _) in cases.items():
        phase = 2 * np.pi * opd / WAVELENGTH
        start = time.perf_counter()
        ours = detector_image(geometry, spot_windows(geometry, phase, WAVELENGTH))
        timings["tiwfs"].append(time.perf_counter() - start)
        start = time.perf_counter()
        frames[name] = (ours, hcipy_frame(hcipy, array, phase))
        timings["HCIPy"].append(time.perf_counter() - start)
    worst = 0.0
    for title, rule in CENTROIDERS.items():
        print(f"\n{title}")
        print(f"{'case':20} {'tiwfs-truth':>12} {'HCIPy-truth':>12} {'tiwfs-HCIPy':>12}")
        for name, (_, tilt) in cases.items():
            if tilt is None:
                tilt = (2 * curvature * cx[None, :] / unit, 2 * curvature * cy[:, None] / unit)
            truth = [np.broadcast_to(t, full.shape) for t in tilt]
            ours, theirs = (
                [c / array.spot_sampling(WAVELENGTH) for c in centroid_offsets(geometry, f, **rule)]
                for f in frames[name]
            )
            between = _largest(ours, theirs, full)
            if rule == CENTROIDERS[CHECKED]:
                worst = max(worst, between)
            print(
                f"{name:20} {_largest(ours, truth, full):12.4f} "
                f"{_largest(theirs, truth, full):12.4f} {between:12.4f}"
            )
    for name, times in timings.items():
        print(f"{name}: {np.median(times) * 1e3:.0f} ms per frame (median of {len(times)})")
    return 0 if worst <= LIMIT else 1


if __name__ == "__main__":
    sys.exit(main())
