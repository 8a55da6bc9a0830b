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

With ``--results`` (no HCIPy needed) it prints instead the tables of
docs/comparison_shack_hartmann.md: ``ShackHartmannSensor``'s error on every comparison case
at 1e4 to 1e7 photons and noiseless (mean of 2 seeds), the configuration sweep (one setting
changed at a time, zonal), the light a flat wave loses off the frame on each pupil and the
per-frame timings.
"""

from __future__ import annotations

import argparse
import math
import os
import sys
import time
from dataclasses import replace

import numpy as np

from tiwfs.analysis.comparison.cases import DEFAULT_CASES, build_case
from tiwfs.analysis.comparison.harness import DEFAULT_SEED, score
from tiwfs.analysis.comparison.sensors import DETECTOR
from tiwfs.analysis.comparison.shack_hartmann_sensor import ShackHartmannSensor
from tiwfs.analysis.execution.executors import use_one_blas_thread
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


#: The results' budgets (photons through the main pupil); None: noiseless.
BUDGETS = (1e4, 1e5, 1e6, 1e7, None)
SEEDS = (DEFAULT_SEED, DEFAULT_SEED + 1)
#: No photon or read noise: the error is the model's and the centroider's alone.
NOISELESS = replace(DETECTOR, read_noise=0.0, shot_noise=False)
#: The sweep's rows: ``ShackHartmannSensor`` keywords changed from the default.
SWEEP = {
    "N = 12": dict(subapertures=12),
    "default (N = 16, 12 pixels, q = 2)": {},
    "N = 24": dict(subapertures=24),
    "8 pixels per lenslet": dict(pixels=8),
    "16 pixels per lenslet": dict(pixels=16),
    "q = 3, 18 pixels": dict(sampling=3.0, pixels=18),
    "centroid threshold 10 %": dict(centroid_threshold=0.10),
    "centroid threshold 20 %": dict(centroid_threshold=0.20),
    "centroid threshold 10 %, whole lenslet window": dict(
        centroid_threshold=0.10, centroid_window=None
    ),
}
SWEEP_CASES = ("table1-case1", "table1-case4", "defocus-8.0")
SWEEP_BUDGETS = (1e4, 1e6, None)


def _errors(sensor: ShackHartmannSensor, case, budget: float | None) -> list[tuple[float, bool]]:
    """(RMS error in waves, failed) of ``sensor`` on ``case``, one per seed (one if noiseless)."""
    if budget is None:
        sensor = replace(sensor, detector=NOISELESS)
    out = []
    for seed in SEEDS[:1] if budget is None else SEEDS:
        result = sensor.measure(case, budget or 1e6, np.random.default_rng(seed))
        out.append((score(case, result.phase)["rms_waves"], result.failure is not None))
    return out


def _cell(errors: list[tuple[float, bool]]) -> str:
    values = [e for e, _ in errors]
    return f"{np.mean(values):.3f}" + ("*" if any(f for _, f in errors) else "")


def results() -> int:
    """Print the page's tables (module docstring), BLAS on one thread as a comparison trial."""
    use_one_blas_thread()
    cases = {name: build_case(name) for name in DEFAULT_CASES}
    start = time.perf_counter()
    print("RMS error (waves, scored as tiwfs compare), mean of seeds", SEEDS, "; *: failure")
    print("budgets:", " / ".join("noiseless" if b is None else f"{b:.0e}" for b in BUDGETS))
    for reconstructor in ("zonal", "modal"):
        sensor = ShackHartmannSensor(reconstructor=reconstructor)
        print(f"\n| Case | truth | {reconstructor} |")
        for name, case in cases.items():
            truth = float(np.std(case.phase[case.support])) / (2 * math.pi)
            cells = [_cell(_errors(sensor, case, b)) for b in BUDGETS]
            print(f"| {name} | {truth:.3f} | " + " / ".join(cells) + " |")
    print(f"\nSweep (zonal), {' / '.join(map(str, SWEEP_CASES))} at", SWEEP_BUDGETS)
    for label, change in SWEEP.items():
        sensor = ShackHartmannSensor(**change)
        row = [
            " / ".join(_cell(_errors(sensor, cases[c], b)) for b in SWEEP_BUDGETS)
            for c in SWEEP_CASES
        ]
        print(f"| {label} | " + " | ".join(row) + " |")
    load = os.getloadavg()[0]
    print(f"\nTime at 1e6 photons (load average {load:.1f}): the first frame of a case (set-up")
    print("included), then medians of the next 6")
    for reconstructor in ("zonal", "modal"):
        for name in ("table1-case1", "table1-case4", "segments-0.5"):
            sensor, case = ShackHartmannSensor(reconstructor=reconstructor), cases[name]
            walls, inside = [], []
            for k in range(7):
                tick = time.perf_counter()
                result = sensor.measure(case, 1e6, np.random.default_rng([DEFAULT_SEED, k]))
                walls.append(time.perf_counter() - tick)
                inside.append(result.seconds)
            print(
                f"{reconstructor} {name} ({case.grid.shape[0]} px grid): first "
                f"{walls[0]:.3f} s, then measure() median {np.median(walls[1:]):.3f} s, "
                f"SensorResult.seconds median {np.median(inside[1:]) * 1e3:.1f} ms"
            )
    # After the timings: these spots are cached like the cases' (the first frames' set-up).
    lost = {}  # a flat wave's light missing from the frame, per pupil (the sinc^2 wings)
    print("\nLenslets lit above the illumination threshold:")
    for case in cases.values():
        geometry = ShackHartmannSensor().retriever(case).geometry
        print(f"  {case.name}: {int(geometry.valid.sum())}")
        flat = spot_windows(geometry, np.zeros(case.grid.shape), case.wavelength)
        image = detector_image(geometry, flat)
        lost[case.amplitude.tobytes()] = 1 - image.sum() / np.sum(geometry.amplitude**2)
    print(f"\nFlat wave's light lost off the frame: {' '.join(f'{v:.2%}' for v in lost.values())}")
    print(f"\n{time.perf_counter() - start:.0f} s in all")
    return 0


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--results", action="store_true", help="the docs page's tables instead")
    if parser.parse_args().results:
        return results()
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
