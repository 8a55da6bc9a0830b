"""pyFFTW, imported once for the rooms that transform (the forward model's row pass, the
deconvolution's filters), or ``None`` where it is not installed (both fall back to
``scipy.fft``).

It lives in the base room, which every room may import, because it belongs to none of them.
"""

from __future__ import annotations

import sys

# pyFFTW imports dask.array (0.5 s) for its dask interface whenever dask is installed; tiwfs
# never uses that interface, so it is blocked during the import (a None entry in sys.modules
# makes that import fail at once) unless something has loaded it already.
_BLOCK_DASK = "dask.array.fft" not in sys.modules
if _BLOCK_DASK:
    sys.modules["dask.array.fft"] = None
try:
    import pyfftw
except ImportError:  # pragma: no cover - exercised where pyFFTW is not installed
    pyfftw = None
finally:
    if _BLOCK_DASK:
        del sys.modules["dask.array.fft"]

__all__ = ["pyfftw"]
