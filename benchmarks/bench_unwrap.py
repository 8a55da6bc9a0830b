"""Timing and failure rate of the phase unwrappers in ``optics.unwrap`` (a script, not a test).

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
import sys
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np
from scipy import ndimage

# Let the script run by path from an uninstalled checkout.
sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
from optics.unwrap import unwrap_least_squares, unwrap_quality  # noqa: E402

SEEDS = range(20)
FAILURE_RAD = 0.1
METHODS: dict[str, Callable[[np.ndarray, np.ndarray], np.ndarray]] = {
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
    inner = segment_flat / 2
    normals = np.deg2rad([0.0, 60.0, 120.0])
    pitch = segment_flat + gap
    centres = [(0.0, 0.0)] + [
        (pitch * np.sin(a), pitch * np.cos(a)) for a in np.deg2rad(np.arange(0, 360, 60))
    ]
    mask = np.zeros((n, n), dtype=bool)
    for cy, cx in centres:
        inside = np.ones((n, n), dtype=bool)
        for t in normals:
            inside &= np.abs((x - cx) * np.cos(t) + (y - cy) * np.sin(t)) <= inner
        mask |= inside
    return mask


def turbulence_map(n: int, rng: np.random.Generator, waves_ptv: float, mask: np.ndarray):
    """Von Karman-like phase screen (outer scale ~ 2 n), scaled to ``waves_ptv`` over mask.

    Filtered on a 2n grid so that the screen is not periodic across the pupil.
    """
    size = 2 * n
    f = np.fft.fftfreq(size)
    f2 = f[:, None] ** 2 + f[None, :] ** 2 + (1.0 / size) ** 2
    spectrum = f2 ** (-11.0 / 12.0) * (
        rng.standard_normal((size, size)) + 1j * rng.standard_normal((size, size))
    )
    screen = np.fft.ifft2(spectrum).real[:n, :n]
    return scale_to_waves(screen, mask, waves_ptv)


def smooth_map(n: int, rng: np.random.Generator, waves_ptv: float, mask: np.ndarray):
    """Random low-order polynomial (up to cubic terms) scaled to ``waves_ptv`` over mask."""
    y, x = (np.mgrid[0:n, 0:n] - (n - 1) / 2) / ((n - 1) / 2)
    terms = [x, y, x * y, x**2 - y**2, x**2 + y**2, x**3, y**3, x**2 * y, x * y**2]
    coeffs = rng.standard_normal(len(terms))
    return scale_to_waves(sum(c * t for c, t in zip(coeffs, terms, strict=True)), mask, waves_ptv)


def scale_to_waves(screen: np.ndarray, mask: np.ndarray, waves_ptv: float) -> np.ndarray:
    """``screen`` rescaled to ``waves_ptv`` waves (radians) peak-to-valley over ``mask``."""
    return 2 * np.pi * waves_ptv * (screen - screen[mask].mean()) / np.ptp(screen[mask])


def max_error(result: np.ndarray, truth: np.ndarray, mask: np.ndarray) -> float:
    """Largest ``|result - truth - 2 pi k|`` over the mask, ``k`` the best integer per region."""
    labels, count = ndimage.label(mask)
    diff = np.where(mask, result - truth, 0.0)
    means = ndimage.mean(diff, labels, np.arange(1, count + 1))
    k = np.concatenate([[0.0], np.round(np.asarray(means) / (2 * np.pi))])
    return float(np.abs(diff - 2 * np.pi * k[labels])[mask].max())


def max_step(truth: np.ndarray, mask: np.ndarray) -> float:
    """Largest true phase change between neighbouring valid pixels (radians)."""
    steps_x = np.abs(np.diff(truth, axis=1))[mask[:, 1:] & mask[:, :-1]]
    steps_y = np.abs(np.diff(truth, axis=0))[mask[1:, :] & mask[:-1, :]]
    return float(max(steps_x.max(), steps_y.max()))


def run_case(mask: np.ndarray, make_truth: Callable[[np.random.Generator], np.ndarray]):
    """Median time (s), failure count and worst true step per method over ``SEEDS``."""
    truths = [make_truth(np.random.default_rng(seed)) for seed in SEEDS]
    worst_step = max(max_step(t, mask) for t in truths)
    rows = {}
    for name, method in METHODS.items():
        method(np.angle(np.exp(1j * truths[0])), mask)  # warm-up
        times, failures = [], 0
        for truth in truths:
            wrapped = np.angle(np.exp(1j * truth))
            start = time.perf_counter()
            result = method(wrapped, mask)
            times.append(time.perf_counter() - start)
            failures += max_error(result, truth, mask) > FAILURE_RAD
        rows[name] = (float(np.median(times)), failures)
    return rows, worst_step


def main() -> None:
    affinity = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else None
    print(f"cores: os.cpu_count() = {os.cpu_count()}, usable by this process = {affinity}")
    print(f"{len(SEEDS)} seeds per case; failure = max |error - 2 pi k| > {FAILURE_RAD} rad\n")
    segments = hexagon_segments(129, segment_flat=40.0, gap=3.0)
    cases = [
        ("turbulence, 129 px disk, 6 waves", disk(129), 129, turbulence_map, 6.0),
        ("turbulence, 99 px disk, 6 waves", disk(99), 99, turbulence_map, 6.0),
        ("turbulence, 99 px disk, 12 waves", disk(99), 99, turbulence_map, 12.0),
        ("smooth, 7 hexagons (129 px), 5 waves", segments, 129, smooth_map, 5.0),
    ]
    header = f"{'case':40s} {'max step':>9s} {'method':>14s} {'median ms':>10s} {'failures':>9s}"
    print(header)
    print("-" * len(header))
    for label, mask, n, generator, waves in cases:
        rows, worst_step = run_case(mask, lambda rng, g=generator, m=mask, s=n, w=waves: g(s, rng, w, m))
        for i, (name, (median, failures)) in enumerate(rows.items()):
            first = (label, f"{worst_step / np.pi:.2f} pi") if i == 0 else ("", "")
            print(
                f"{first[0]:40s} {first[1]:>9s} {name:>14s} {1e3 * median:10.2f} "
                f"{failures:>4d}/{len(SEEDS)}"
            )


if __name__ == "__main__":
    main()
