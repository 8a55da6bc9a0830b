"""Threads for the focal transform's passes: how many a ``workers`` value means, and one
process-wide pool that runs a pass's shares side by side.

``scipy.fft`` releases the GIL inside its transforms and numpy inside its element-wise
loops, so the column pass's shares, and the row pass's blocks with their ``|E|^2``, run in
parallel threads; doing each row block's ``|E|^2`` right after its transform, in the same
thread, keeps the block in that core's cache (the whole frame's ``np.abs`` after one
threaded ``fft`` ran on one core).
"""

from __future__ import annotations

import os
import threading
from collections.abc import Callable, Sequence
from concurrent.futures import ThreadPoolExecutor
from typing import TypeVar

Share = TypeVar("Share")

#: The pool of this process (``(pid, pool)``: a forked child builds its own, since threads do
#: not survive a fork).
_POOL: tuple[int, ThreadPoolExecutor] | None = None
_POOL_LOCK = threading.Lock()


def thread_count(workers: int) -> int:
    """The threads ``workers`` asks for, as ``scipy.fft`` reads it: a positive count as it
    is, ``-1`` every core, ``-k`` every core but ``k - 1``."""
    if workers == 0:
        raise ValueError(
            f"workers must be a positive thread count or negative (-1: every core), got {workers}"
        )
    cores = os.cpu_count() or 1
    return workers if workers > 0 else max(1, cores + 1 + workers)


def run_shares(work: Callable[[Share], None], shares: Sequence[Share]) -> None:
    """``work(share)`` for every share: in the calling thread for one share, else side by
    side in the process's pool (the calling thread waits, and a share's exception is
    raised here)."""
    if len(shares) <= 1:
        for share in shares:
            work(share)
        return
    for _ in _pool().map(work, shares):
        pass


def _pool() -> ThreadPoolExecutor:
    global _POOL
    with _POOL_LOCK:  # two threads' first frames must not build two pools
        if _POOL is None or _POOL[0] != os.getpid():
            _POOL = (os.getpid(), ThreadPoolExecutor(thread_count(-1), "tiwfs-fft"))
        return _POOL[1]
