"""Time what ``tiwfs compare`` waits on (issue 25): BLAS threads and the study runner's executors.

Run from the repository root::

    .venv/bin/python benchmarks/bench_compare.py          # --quick's cases and budgets
    .venv/bin/python benchmarks/bench_compare.py --full   # the default run (minutes)

Two tables, each timed in this one run (a shared machine: compare the ratios):

1. One phase-diversity retrieval (``defocus-2.0`` at 1e8 photons, the default run's noise
   generator), alternately with this process's BLAS threads and with one (threadpoolctl), three
   rounds: the medians and their ratio, and how far the two maps' errors differ.
2. :func:`~tiwfs.analysis.comparison.harness.run_comparison` serially (``scheduler="serial"``)
   and on the local process pool (the usable cores): wall time, this process's CPU time, the
   ratio, and whether the rows (less their timings) are identical.

Timings are printed, never asserted.  Exit status 1 if the executors' rows differ or the two
BLAS settings' errors differ by more than 1e-6 of their value.
"""

from __future__ import annotations

import statistics
import sys
import time

import numpy as np
from threadpoolctl import threadpool_info, threadpool_limits

from tiwfs.analysis.bench.arguments import script_parser
from tiwfs.analysis.cli.compare import DEFAULT_PHOTONS, QUICK_PHOTONS
from tiwfs.analysis.comparison.cases import DEFAULT_CASES, QUICK_CASES, build_case
from tiwfs.analysis.comparison.harness import (
    DEFAULT_SEED,
    default_sensors,
    run_comparison,
    score,
)
from tiwfs.analysis.execution.executors import usable_cores

ROUNDS = 3
CASE, BUDGET, ROW = "defocus-2.0", 1e8, "phase diversity"


def _diversity(case, one_thread: bool) -> tuple[float, float]:
    """Seconds and error (waves RMS) of one phase-diversity measurement of ``case``."""
    sensors = default_sensors()
    i = [sensor.name for sensor in sensors].index(ROW)
    # The default run's generator of this measurement (its case k, budget j and row i).
    k, j = DEFAULT_CASES.index(CASE), DEFAULT_PHOTONS.index(BUDGET)
    rng = np.random.default_rng([DEFAULT_SEED, k, j, i])
    sensor = sensors[i]
    start = time.perf_counter()
    if one_thread:
        with threadpool_limits(limits=1, user_api="blas"):
            result = sensor.measure(case, BUDGET, rng)
    else:
        result = sensor.measure(case, BUDGET, rng)
    return time.perf_counter() - start, score(case, result.phase)["rms_waves"]


def blas_table() -> bool:
    """Table 1; True when both settings give the same error to 1e-6."""
    threads = max(i["num_threads"] for i in threadpool_info() if i["user_api"] == "blas")
    case = build_case(CASE)
    times: dict[bool, list[float]] = {False: [], True: []}
    errors = {}
    for _ in range(ROUNDS):
        for one in (False, True):
            seconds, errors[one] = _diversity(case, one)
            times[one].append(seconds)
    many, one = statistics.median(times[False]), statistics.median(times[True])
    change = abs(errors[True] - errors[False]) / errors[False]
    print(f"{ROW}, {CASE}, {BUDGET:.0e} photons, medians of {ROUNDS} rounds")
    print(f"  {threads} BLAS threads: {many:7.2f} s   1 BLAS thread: {one:7.2f} s   "
          f"ratio {many / one:.2f}x")  # fmt: skip
    print(f"  error change {change:.1e} of {errors[False]:.4f} waves RMS")
    return change <= 1e-6


def _rows(measurements) -> list[dict]:
    return [{k: v for k, v in m.row().items() if k != "seconds"} for m in measurements]


def executor_table(full: bool) -> bool:
    """Table 2; True when the serial and the pooled rows are identical."""
    cases, photons = (DEFAULT_CASES, DEFAULT_PHOTONS) if full else (QUICK_CASES, QUICK_PHOTONS)
    runs = {}
    for label, scheduler in (("serial", "serial"), (f"local pool, {usable_cores()}", None)):
        wall, cpu = time.perf_counter(), time.process_time()
        _, measurements = run_comparison(cases, photons, scheduler=scheduler, progress=False)
        runs[label] = (time.perf_counter() - wall, time.process_time() - cpu, _rows(measurements))
    (serial, (s_wall, s_cpu, s_rows)), (pool, (p_wall, p_cpu, p_rows)) = runs.items()
    print(f"run_comparison, {'the default run' if full else '--quick'}: {len(s_rows)} measurements")
    print(f"  {serial}: {s_wall:6.1f} s wall, {s_cpu:6.1f} s CPU here")
    print(f"  {pool} workers: {p_wall:6.1f} s wall ({s_wall / p_wall:.2f}x), "
          f"{p_cpu:.1f} s CPU here; rows identical: {p_rows == s_rows}")  # fmt: skip
    return p_rows == s_rows


def main(argv: list[str] | None = None) -> int:
    parser = script_parser(__doc__)
    parser.add_argument(
        "--full", action="store_true", help="the default run's cases and budgets (minutes)"
    )
    args = parser.parse_args(argv)
    same_error = blas_table()
    same_rows = executor_table(args.full)
    return 0 if same_error and same_rows else 1


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
