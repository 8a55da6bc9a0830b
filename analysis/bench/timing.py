"""Wall times of repeated calls, for the benchmarks (never for a test threshold)."""

from __future__ import annotations

import time
from collections.abc import Callable

import numpy as np


def call_seconds(function: Callable[[], object], repeats: int, warmup: int) -> list[float]:
    """Seconds taken by each of ``repeats`` calls of ``function()``, after ``warmup`` untimed
    calls (plans, caches and page faults settle in those)."""
    for _ in range(warmup):
        function()
    times = []
    for _ in range(repeats):
        start = time.perf_counter()
        function()
        times.append(time.perf_counter() - start)
    return times


def interleaved_seconds(
    functions: dict[str, Callable[[], object]],
    rounds: int,
    clock: Callable[[], float] = time.perf_counter,
) -> dict:
    """Seconds of each call, the functions called in turn ``rounds`` times after a warm-up,
    so that the load of a shared machine falls on all of them alike.

    ``clock`` is wall time by default; ``time.thread_time`` (the calling thread's CPU time)
    times single-threaded calls without the time other processes hold the core.

    Each timed call follows an untimed one of the same function: that one absorbs what the
    previous function left behind (OpenBLAS's threads, which HCIPy's matrix products wake,
    spin for about 0.1 s afterwards; caches filled with other arrays).
    """
    for function in functions.values():
        for _ in range(2):
            function()
    times = {name: [] for name in functions}
    for _ in range(rounds):
        for name, function in functions.items():
            function()
            start = clock()
            function()
            times[name].append(clock() - start)
    return {name: np.array(values) for name, values in times.items()}


def ratio_table(times: dict[str, np.ndarray], references: dict[str, str]) -> str:
    """Each row's median (ms) and the medians of its per-round ratios to each reference
    (``{column title: row name}``)."""
    head = f"{'':<52}{'median ms':>10}" + "".join(f"{title:>14}" for title in references)
    lines = [head]
    for name, values in times.items():
        ratios = (float(np.median(values / times[row])) for row in references.values())
        lines.append(
            f"{name:<52}{np.median(values) * 1e3:>10.2f}" + "".join(f"{r:>14.2f}" for r in ratios)
        )
    return "\n".join(lines)
