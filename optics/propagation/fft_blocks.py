"""The FFT path's transforms: blocks of the detector's rows or of the lit columns, each on the
thread that uses it, in a buffer that stays in that core's cache.

FFTW's estimated plans (through pyFFTW, :mod:`tiwfs.optics.pupil.fftw`) transform a block of
64 rows of 1024 pixels that stays in cache 2.5x faster than ``scipy.fft`` (pocketfft) does (84
against 209 us, one thread, measured on the 2-core development machine; on the whole 1024^2
array, out of cache, the two are within 6 %), and 71 lit columns of 1024 pixels 1.4x faster
(210 against 288 us).  Estimated plans are chosen without timing, so every process makes the
same plan and the same bits; they are made once per thread, block shape and axis, on aligned
buffers kept with them.  Where pyFFTW is not installed, ``scipy.fft`` transforms the same
blocks.
"""

from __future__ import annotations

import threading
from collections.abc import Callable

import numpy as np
import scipy.fft as sfft

from tiwfs.optics.pupil.fftw import pyfftw

#: An input block and the transform of it along its axis (a block of the same shape, valid
#: until the next call on this thread).
Block = tuple[np.ndarray, Callable[[], np.ndarray]]

#: Per thread: ``(shape, axis, dtype) -> Block``.
_PLANS = threading.local()


def fft_block(shape: tuple[int, int], axis: int, dtype: np.dtype) -> Block:
    """This thread's input block of ``shape`` and ``dtype`` and the function that returns its
    forward DFT along ``axis``.

    The input block is the caller's to fill and to use within one task (another frame's task
    on this thread reuses it); the transform leaves it as it was (out of place), so entries
    written as zero stay zero from one call to the next.
    """
    plans = getattr(_PLANS, "plans", None)
    if plans is None:
        plans = _PLANS.plans = {}
    key = (tuple(shape), axis, np.dtype(dtype).str)
    if key not in plans:
        plans[key] = _made(tuple(shape), axis, np.dtype(dtype))
    return plans[key]


def _made(shape: tuple[int, int], axis: int, dtype: np.dtype) -> Block:
    if pyfftw is None:
        block = np.zeros(shape, dtype=dtype)
        return block, lambda: sfft.fft(block, axis=axis, workers=1)
    block = pyfftw.zeros_aligned(shape, dtype=dtype)
    output = pyfftw.empty_aligned(shape, dtype=dtype)
    plan = pyfftw.FFTW(block, output, axes=(axis,), flags=("FFTW_ESTIMATE",), threads=1)
    return block, plan
