"""The sensor study's Fourier-engine frames on numpy's default BLAS threads and on one thread.

A script, not a test (timings are measured, never asserted)::

    .venv/bin/python benchmarks/bench_sensor_blas.py [--repeats 3]

``tiwfs optimize analysis/examples/optimize_sensor.toml`` spends most of its time in
``Conditions.measure``: broadband frames whose off-design wavelengths are matrix Fourier
transforms (``FocalPropagator``'s MFT path, complex64 products).  ``run_study`` runs them on
one BLAS thread (``use_one_blas_thread``); this script times the same measurements, from the
example study, with the BLAS threads numpy starts with and with one thread, interleaved,
and prints the median of ``--repeats`` and the ratio to the default in the same run.  The
figures differ only by the products' rounding (printed: the largest relative difference).
"""

from __future__ import annotations

import argparse
import statistics
import time
import tomllib
from pathlib import Path

from threadpoolctl import threadpool_info, threadpool_limits

from tiwfs.analysis.optimization.sensor.laws import Point
from tiwfs.analysis.optimization.sensor.study import load_sensor_study

EXAMPLE = Path(__file__).resolve().parents[1] / "analysis" / "examples" / "optimize_sensor.toml"
#: One noiseless broadband point and one noisy point of the check (6 seeds), both delayed.
CASES = (("noiseless, 9 wavelengths", Point(0.1, 3.4, 0.05), None, ()),
         ("1e6 photons, 6 seeds", Point(0.12, 3.2, 0.025), 1e6, tuple(range(6))))  # fmt: skip


def timed(conditions, point, photons, seeds, threads: int | None) -> tuple[float, float]:
    """Seconds of one fresh ``measure`` (no layout or figure reused) and its RMS (m)."""
    conditions.built.clear()
    start = time.perf_counter()
    if threads is None:
        rms = conditions.measure(point, photons, True, seeds)["rms"]
    else:
        with threadpool_limits(limits=threads, user_api="blas"):
            rms = conditions.measure(point, photons, True, seeds)["rms"]
    return time.perf_counter() - start, rms


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=3)
    args = parser.parse_args()
    conditions = load_sensor_study(tomllib.loads(EXAMPLE.read_text()), EXAMPLE).conditions
    default = max(pool["num_threads"] for pool in threadpool_info() if pool["user_api"] == "blas")
    print(f"BLAS threads by default: {default}")
    print(f"{'measurement':26s} {'default [s]':>12s} {'1 thread [s]':>13s} {'ratio':>6s} "
          f"{'rel. diff':>10s}")  # fmt: skip
    for label, point, photons, seeds in CASES:
        runs = {None: [], 1: []}
        values = {}
        for _ in range(args.repeats):
            for threads in runs:  # interleaved: the machine's load falls on both alike
                seconds, values[threads] = timed(conditions, point, photons, seeds, threads)
                runs[threads].append(seconds)
        base, one = (statistics.median(runs[k]) for k in (None, 1))
        difference = abs(values[1] - values[None]) / values[None]
        print(f"{label:26s} {base:12.2f} {one:13.2f} {one / base:6.2f} {difference:10.1e}")


if __name__ == "__main__":
    main()
