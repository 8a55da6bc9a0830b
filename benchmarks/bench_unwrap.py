"""Timing and failure rate of the phase unwrappers in ``tiwfs.optics.retrieval.unwrap`` (a script,
not a test).

Run from the repository root::

    .venv/bin/python benchmarks/bench_unwrap.py

For each case and seed a known smooth phase map is wrapped with ``np.angle(np.exp(1j phi))``
and unwrapped by each method.  A run fails when ``max |unwrapped - truth - 2 pi k| > 0.1`` rad,
``k`` an integer chosen per connected region of the mask (separate regions are ambiguous by
independent multiples of 2 pi, so that is not counted as a failure).  Timings are medians over
the seeds, after one warm-up call per case and method.
"""

from __future__ import annotations

import os
import time
from collections.abc import Callable

import numpy as np
from scipy import ndimage

from tiwfs.analysis.bench.arguments import script_parser
from tiwfs.analysis.execution.executors import usable_cores
from tiwfs.optics.retrieval.unwrap import unwrap_least_squares, unwrap_quality

SEEDS = range(20)
FAILURE_RAD = 0.1
METHODS = {
    "quality": unwrap_quality,
    "least-squares": unwrap_least_squares,
}


def disk(n: int) -> np.ndarray:
    """Disk of diameter ``n`` pixels filling an ``n x n`` array."""
    half = (n - 1) / 2
    y, x = np.mgrid[0:n, 0:n] - half
    return x**2 + y**2 <= half**2


def hexagon_segments(n: int, segment_flat: float, gap: float) -> np.ndarray:
    """Seven flat-sided hexagons (one central, six around) separated by ``gap`` pixels.

    ``segment_flat`` is each hexagon's flat-to-flat width in pixels; a point is inside a
    hexagon of inner radius ``a`` when its projections on the three directions normal to the
    sides (0, 60, 120 degrees) are all within ``a``.
    """
    y, x = np.mgrid[0:n, 0:n] - (n - 1) / 2
    normals = np.deg2rad([0.0, 60.0, 120.0])
    pitch = segment_flat + gap
    centres = [(0.0, 0.0)] + [
        (pitch * np.sin(a), pitch * np.cos(a)) for a in np.deg2rad(np.arange(0, 360, 60))
    ]
    mask = np.zeros((n, n), dtype=bool)
    for cy, cx in centres:
        inside = np.ones((n, n), dtype=bool)
        for t in normals:
            inside &= np.abs((x - cx) * np.cos(t) + (y - cy) * np.sin(t)) <= segment_flat / 2
        mask |= inside
    return mask


def scale_to_waves(screen: np.ndarray, mask: np.ndarray, waves_ptv: float) -> np.ndarray:
    """``screen`` rescaled to ``waves_ptv`` waves (radians) peak-to-valley over ``mask``."""
    return 2 * np.pi * waves_ptv * (screen - screen[mask].mean()) / np.ptp(screen[mask])


def turbulence_map(rng: np.random.Generator, mask: np.ndarray, waves_ptv: float) -> np.ndarray:
    """Von Karman phase screen (outer scale twice the array), ``waves_ptv`` waves over mask.

    Filtered on a grid twice the mask's size so that the screen is not periodic across it.
    """
    n = mask.shape[0]
    f = np.fft.fftfreq(2 * n)
    f2 = f[:, None] ** 2 + f[None, :] ** 2 + (1.0 / (2 * n)) ** 2
    noise = rng.standard_normal((2 * n, 2 * n)) + 1j * rng.standard_normal((2 * n, 2 * n))
    # Amplitude ~ f^(-11/6): the Kolmogorov phase power spectrum f^(-11/3).
    screen = np.fft.ifft2(f2 ** (-11.0 / 12.0) * noise).real[:n, :n]
    return scale_to_waves(screen, mask, waves_ptv)


def polynomial_map(rng: np.random.Generator, mask: np.ndarray, waves_ptv: float) -> np.ndarray:
    """Random polynomial up to cubic terms, ``waves_ptv`` waves peak-to-valley over mask."""
    n = mask.shape[0]
    y, x = (np.mgrid[0:n, 0:n] - (n - 1) / 2) / ((n - 1) / 2)
    terms = np.array([x, y, x * y, x**2 - y**2, x**2 + y**2, x**3, y**3, x**2 * y, x * y**2])
    screen = np.tensordot(rng.standard_normal(len(terms)), terms, axes=1)
    return scale_to_waves(screen, mask, waves_ptv)


def max_error(result: np.ndarray, truth: np.ndarray, mask: np.ndarray) -> float:
    """Largest ``|result - truth - 2 pi k|`` over the mask, ``k`` the best integer per region."""
    labels, count = ndimage.label(mask)
    diff = np.where(mask, result - truth, 0.0)
    means = np.asarray(ndimage.mean(diff, labels, np.arange(1, count + 1)))
    k = np.concatenate([[0.0], np.round(means / (2 * np.pi))])
    return float(np.abs(diff - 2 * np.pi * k[labels])[mask].max())


def max_step(truth: np.ndarray, mask: np.ndarray) -> float:
    """Largest true phase change between neighbouring valid pixels (radians)."""
    steps_x = np.abs(np.diff(truth, axis=1))[mask[:, 1:] & mask[:, :-1]]
    steps_y = np.abs(np.diff(truth, axis=0))[mask[1:, :] & mask[:-1, :]]
    return float(max(steps_x.max(), steps_y.max()))


def time_method(
    method: Callable[[np.ndarray, np.ndarray], np.ndarray],
    mask: np.ndarray,
    truths: list[np.ndarray],
) -> tuple[float, int]:
    """Median time (s) after one warm-up call, and number of failures, over ``truths``."""
    method(np.angle(np.exp(1j * truths[0])), mask)
    times, failures = [], 0
    for truth in truths:
        wrapped = np.angle(np.exp(1j * truth))
        start = time.perf_counter()
        result = method(wrapped, mask)
        times.append(time.perf_counter() - start)
        failures += max_error(result, truth, mask) > FAILURE_RAD
    return float(np.median(times)), failures


def main() -> None:
    print(f"cores: os.cpu_count() = {os.cpu_count()}, usable by this process = {usable_cores()}")
    print(
        f"{len(SEEDS)} seeds per case; failure = max |error - 2 pi k| > {FAILURE_RAD} rad "
        "(k per region)"
    )
    print(
        "'steps > pi' = seeds whose true map has a neighbour step above pi (no exactness guarantee)"
    )
    print()
    segments = hexagon_segments(129, segment_flat=40.0, gap=3.0)
    cases = [
        ("turbulence, 129 px disk, 4 waves", disk(129), turbulence_map, 4.0),
        ("turbulence, 129 px disk, 6 waves", disk(129), turbulence_map, 6.0),
        ("turbulence, 99 px disk, 4 waves", disk(99), turbulence_map, 4.0),
        ("turbulence, 99 px disk, 6 waves", disk(99), turbulence_map, 6.0),
        ("polynomial, 7 hexagons 129 px, 5 waves", segments, polynomial_map, 5.0),
    ]
    header = f"{'case':40s} {'steps > pi':>10s} {'method':>14s} {'median ms':>10s} {'failures':>9s}"
    print(header)
    print("-" * len(header))
    for label, mask, generator, waves in cases:
        truths = [generator(np.random.default_rng(seed), mask, waves) for seed in SEEDS]
        steep = sum(max_step(truth, mask) > np.pi for truth in truths)
        steep_column = f"{steep:>7d}/{len(SEEDS)}"
        for name, method in METHODS.items():
            median, failures = time_method(method, mask, truths)
            print(
                f"{label:40s} {steep_column:>10s} {name:>14s} {1e3 * median:10.2f} "
                f"{failures:>6d}/{len(SEEDS)}"
            )
            label = steep_column = ""


if __name__ == "__main__":
    script_parser(__doc__).parse_args()  # no arguments; --help: the docstring
    main()
