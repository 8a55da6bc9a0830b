"""The passes' thread counts and the pool that runs their shares."""

import os
import threading

import pytest

from tiwfs.optics.propagation.threads import run_shares, thread_count


def test_thread_count_reads_workers_as_scipy_fft_does():
    cores = os.cpu_count() or 1
    assert thread_count(3) == 3
    assert thread_count(-1) == cores
    assert thread_count(-2) == max(1, cores - 1)
    assert thread_count(-10 * cores) == 1
    with pytest.raises(ValueError, match="workers must be .* got 0"):
        thread_count(0)


def test_run_shares_calls_every_share_once_and_waits_for_them():
    seen, lock = [], threading.Lock()

    def work(share: int) -> None:
        with lock:
            seen.append((share, threading.current_thread().name))

    run_shares(work, list(range(7)))
    assert sorted(s for s, _ in seen) == list(range(7))
    seen.clear()
    run_shares(work, [42])  # one share: the calling thread, no pool
    assert seen == [(42, threading.current_thread().name)]


def test_a_shares_exception_reaches_the_caller():
    def work(share: int) -> None:
        if share == 2:
            raise RuntimeError("share 2 failed")

    with pytest.raises(RuntimeError, match="share 2 failed"):
        run_shares(work, [0, 1, 2, 3])
