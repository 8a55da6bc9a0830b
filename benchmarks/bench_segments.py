"""Failure rate and timing of segment-piston estimates beyond half a wave (a script, not a test).

Run from the repository root::

    .venv/bin/python benchmarks/bench_segments.py

For 7 segments (one ring) and 18 (two rings, no centre) and each seed, pistons uniform in
``+-2 lambda_1`` plus tip/tilt of up to ``lambda_1 / 10`` across a segment are simulated at
``lambda_1 = 1.0 um`` and ``lambda_2 = 1.1 um`` on one detector (fixed pitch: each wavelength
has its own pupil grid, 58 pixels across the pupil at ``lambda_1``, frames 256 x 256).
Pistons are estimated relative to segment 0 (the centre, or the first ring's first segment)
by

* single wavelength + quality-guided unwrapping: per-segment median of the ``lambda_1`` map;
* single wavelength + least-squares unwrapping: the same with ``unwrap="least-squares"``;
* two wavelengths: :func:`tiwfs.optics.retrieval.two_wavelength.two_wavelength_estimate` on both
maps
  (retrieved without unwrapping, which it does not need).

A run fails when any piston errs by more than ``lambda_1 / 10``.  Times are medians over the
seeds of the whole estimate from the frame(s): retrieval(s) plus segment statistics, after
one warm-up run; the simulation is not timed.
"""

from __future__ import annotations

import os
import time
from collections.abc import Callable

import numpy as np

from tiwfs.analysis.bench.arguments import script_parser
from tiwfs.analysis.execution.executors import usable_cores
from tiwfs.optics.propagation.imaging import psf
from tiwfs.optics.propagation.two_arm import two_arm_pupil
from tiwfs.optics.pupil.apertures import HexSegmentedPupil
from tiwfs.optics.pupil.sampling import Geometry, Sampling
from tiwfs.optics.retrieval.retriever import Retriever
from tiwfs.optics.retrieval.two_wavelength import segment_labels, two_wavelength_estimate

SEEDS = range(20)
N = 256
FOCAL = 10.0
LAM1, LAM2 = 1.0e-6, 1.1e-6
PITCH = LAM1 * FOCAL / (N * 0.01)  # detector pitch giving a 1 cm OTF pixel at LAM1
GEOMETRY = Geometry(0.29, 0.025, 0.92)
GAP = 0.015
ERODE = GEOMETRY.reference_radius + 0.005
FAILURE = LAM1 / 10
PUPILS = {
    "7 segments": HexSegmentedPupil.inscribed(GEOMETRY.pupil_radius, 1, gap=GAP),
    "18 segments": HexSegmentedPupil.inscribed(
        GEOMETRY.pupil_radius, 2, gap=GAP, include_centre=False
    ),
}


def sampling(wavelength: float) -> Sampling:
    return Sampling(N, wavelength, FOCAL, PITCH)


def simulate(
    pupil: HexSegmentedPupil, seed: int
) -> tuple[np.ndarray, tuple[np.ndarray, np.ndarray]]:
    """True relative pistons and the two frames of one seed."""
    rng = np.random.default_rng(seed)
    count = len(pupil.centres)
    piston = rng.uniform(-2, 2, count) * LAM1
    slope = 0.1 * LAM1 / pupil.flat_to_flat
    tip, tilt = (rng.uniform(-1, 1, count) * slope for _ in range(2))
    frames = []
    for wavelength in (LAM1, LAM2):
        frame_sampling = sampling(wavelength)
        arms = two_arm_pupil(
            N,
            frame_sampling.pupil_pixel,
            GEOMETRY,
            main_opd=lambda x, y: pupil.segment_opd(x, y, piston, tip, tilt),
            main_aperture=pupil,
        )
        frames.append(psf(arms, frame_sampling))
    return piston - piston[0], tuple(frames)


def single_wavelength(pupil: HexSegmentedPupil, unwrap: str) -> Callable:
    """Estimator: per-segment median of the unwrapped ``lambda_1`` map, relative to segment 0."""
    retriever = Retriever(GEOMETRY, sampling(LAM1), support=pupil, unwrap=unwrap)

    def estimate(frames: tuple[np.ndarray, np.ndarray]) -> tuple[np.ndarray, bool | None]:
        retrieval = retriever.retrieve(frames[0])
        labels = segment_labels(retrieval, pupil, ERODE)
        levels = np.array([np.median(retrieval.wfe[labels == k]) for k in range(labels.max() + 1)])
        return levels - levels[0], None  # nothing to flag: it cannot tell

    return estimate


def two_wavelengths(pupil: HexSegmentedPupil) -> Callable:
    """Estimator: synthetic-wavelength pistons from both frames (no unwrapping needed)."""
    retrievers = [
        Retriever(GEOMETRY, sampling(lam), support=pupil, unwrap="none") for lam in (LAM1, LAM2)
    ]

    def estimate(frames: tuple[np.ndarray, np.ndarray]) -> tuple[np.ndarray, bool]:
        first, second = (r.retrieve(f) for r, f in zip(retrievers, frames, strict=True))
        result = two_wavelength_estimate(first, second, pupil, erode=ERODE)
        return result.pistons, bool(result.trusted.all())

    return estimate


def run(estimate: Callable, cases: list) -> tuple[float, int, int, float, int | None]:
    """Median time (s), failed runs, wrong segments, worst error of good runs, flagged runs
    (None for an estimator without trust flags)."""
    estimate(cases[0][1])
    times, failures, wrong, worst, flagged = [], 0, 0, 0.0, 0
    for truth, frames in cases:
        start = time.perf_counter()
        pistons, trusted = estimate(frames)
        times.append(time.perf_counter() - start)
        error = np.abs(pistons - truth)
        bad = int(np.count_nonzero(error > FAILURE))
        failures += bad > 0
        wrong += bad
        flagged = None if trusted is None else flagged + (not trusted)
        if not bad:
            worst = max(worst, float(error.max()))
    return float(np.median(times)), failures, wrong, worst, flagged


def main() -> None:
    print(f"cores: os.cpu_count() = {os.cpu_count()}, usable by this process = {usable_cores()}")
    print(
        f"{len(SEEDS)} seeds; pistons uniform in +-2 lambda_1 (lambda_1 = {LAM1 * 1e6:g} um, "
        f"lambda_2 = {LAM2 * 1e6:g} um, Lambda = {LAM1 * LAM2 / (LAM2 - LAM1) * 1e6:g} um); "
        f"failure = any piston off by > lambda_1 / 10"
    )
    print()
    header = (
        f"{'pupil':12s} {'method':32s} {'failures':>9s} {'wrong segs':>11s} "
        f"{'worst ok (lam)':>15s} {'flagged':>8s} {'median ms':>10s}"
    )
    print(header)
    print("-" * len(header))
    for label, pupil in PUPILS.items():
        cases = [simulate(pupil, seed) for seed in SEEDS]
        # The reference segment is 0 by construction: count the others only.
        total = len(cases) * (len(pupil.centres) - 1)
        methods = {
            "1 wavelength + quality unwrap": single_wavelength(pupil, "quality"),
            "1 wavelength + least-squares": single_wavelength(pupil, "least-squares"),
            "2 wavelengths (synthetic)": two_wavelengths(pupil),
        }
        for name, estimate in methods.items():
            median, failures, wrong, worst, flagged = run(estimate, cases)
            worst_column = f"{worst / LAM1:.4f}" if failures < len(cases) else "-"
            flagged_column = "-" if flagged is None else str(flagged)
            print(
                f"{label:12s} {name:32s} {failures:>5d}/{len(cases):<3d} "
                f"{wrong:>6d}/{total:<4d} {worst_column:>15s} {flagged_column:>8s} "
                f"{1e3 * median:10.2f}"
            )
            label = ""


if __name__ == "__main__":
    script_parser(__doc__).parse_args()  # no arguments; --help: the docstring
    main()
