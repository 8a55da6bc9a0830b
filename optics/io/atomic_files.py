"""Files written whole or not at all: a temporary file in the target's folder, then a rename.

A reader, or a run killed while writing, sees the old file or the new one, never a part of one;
:mod:`tiwfs.optics.io.fits_io` writes its FITS files this way and the reports of
:mod:`tiwfs.analysis.reporting.report` their text files.
"""

from __future__ import annotations

import os
import tempfile
from collections.abc import Callable
from pathlib import Path


def replace_atomically(path: str | os.PathLike, write: Callable[[Path], None]) -> None:
    """Call ``write(temporary)`` on a new file beside ``path``, then rename it over ``path``.

    The temporary file is removed when ``write`` raises (or the run is interrupted), so a
    failed write leaves ``path`` as it was.
    """
    path = Path(path)
    handle, name = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    temporary = Path(name)
    umask = os.umask(0)  # read it (mkstemp makes 0600; the file gets the usual 0666 - umask)
    os.umask(umask)
    try:
        os.fchmod(handle, 0o666 & ~umask)
        os.close(handle)
        write(temporary)
        os.replace(temporary, path)
    except BaseException:
        temporary.unlink(missing_ok=True)
        raise


def write_text_atomically(path: str | os.PathLike, text: str) -> None:
    """Write ``text`` (UTF-8, newlines as given) to ``path`` by :func:`replace_atomically`."""

    def write(temporary: Path) -> None:
        with open(temporary, "w", encoding="utf-8", newline="") as stream:
            stream.write(text)

    replace_atomically(path, write)
