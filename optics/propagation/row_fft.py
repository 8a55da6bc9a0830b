"""The row pass's transforms: a few detector rows at a time, on the thread that squares them.

FFTW's estimated plans (through pyFFTW, :mod:`tiwfs.optics.pupil.fftw`) transform a block of
64 rows of 1024 pixels that stays in a core's cache 2.5x faster than ``scipy.fft``
(pocketfft) does (84 against 209 us, one thread, measured on the 2-core development
machine; on the whole 1024^2 array, out of cache, the two are within 6 %).  Estimated plans
are chosen without timing, so every process makes the same plan and the same bits; they are
made once per thread and block shape, on aligned buffers kept with them.  Where pyFFTW is not
installed, ``scipy.fft`` transforms the same blocks.
"""

from __future__ import annotations

import threading
from collections.abc import Callable

import numpy as np
import scipy.fft as sfft

from tiwfs.optics.pupil.fftw import pyfftw

#: An input block and the transform of its rows.
Block = tuple[np.ndarray, Callable[[], np.ndarray]]

#: Per thread: ``(rows, width, dtype) -> Block``.
_PLANS = threading.local()


def row_block(rows: int, width: int, dtype: np.dtype) -> Block:
    """This thread's input block of ``rows x width`` samples of ``dtype`` and the function
    that returns its rows' forward DFT (a block of the same shape, valid until the next call).

    The input block is the caller's to fill; the transform leaves it as it was (out of
    place), so columns written as zero stay zero from one call to the next.
    """
    plans = getattr(_PLANS, "plans", None)
    if plans is None:
        plans = _PLANS.plans = {}
    key = (rows, width, np.dtype(dtype).str)
    if key not in plans:
        plans[key] = _made(rows, width, np.dtype(dtype))
    return plans[key]


def _made(rows: int, width: int, dtype: np.dtype) -> Block:
    if pyfftw is None:
        block = np.zeros((rows, width), dtype=dtype)
        return block, lambda: sfft.fft(block, axis=1, workers=1)
    block = pyfftw.zeros_aligned((rows, width), dtype=dtype)
    output = pyfftw.empty_aligned((rows, width), dtype=dtype)
    plan = pyfftw.FFTW(block, output, axes=(1,), flags=("FFTW_ESTIMATE",), threads=1)
    return block, plan
