"""The trial store: finished trials of one study in an SQLite file, one row per trial index.

Rows are committed one by one as results arrive, so a run stopped in any way keeps every trial
that had finished, and a resumed run (:func:`tiwfs.analysis.execution.runner.run_trials` with
``resume=True``) finds them here.  A trial's result is kept as strict JSON text (see
:mod:`tiwfs.analysis.json_values`: NaN and infinity are stored as ``null``).
"""

from __future__ import annotations

import contextlib
import fcntl
import hashlib
import json
import os
import sqlite3
import time
from collections.abc import Iterator, Mapping
from pathlib import Path
from typing import Any

from tiwfs.analysis.json_values import json_value

__all__ = [
    "LOCK_NAME",
    "STORE_FORMAT",
    "STORE_NAME",
    "DamagedStoreError",
    "FolderLockedError",
    "StudyMismatchError",
    "TrialStore",
    "encode_result",
    "lock_folder",
    "study_key",
]

#: File name of the store inside a study directory (see :meth:`TrialStore.in_directory`).
STORE_NAME = "trials.sqlite"
#: Version of the store's tables, recorded in the file.
STORE_FORMAT = 1
#: File whose lock marks a study directory as in use (see :func:`lock_folder`).
LOCK_NAME = ".tiwfs.lock"


class StudyMismatchError(ValueError):
    """A store holds the trials of another study (or seed) than the one asked for."""


class DamagedStoreError(ValueError):
    """A store file is not a readable trial store (truncated, overwritten, edited)."""

    def __init__(self, path: Path, what: str):
        super().__init__(
            f"{path}: damaged trial store ({what}): move it aside (mv {path} {path}.damaged)"
            " and run the study again; its trials are run anew"
        )


class FolderLockedError(OSError):
    """Another run holds the study directory (:func:`lock_folder`)."""


@contextlib.contextmanager
def lock_folder(directory: str | os.PathLike) -> Iterator[Path]:
    """Hold ``directory`` (created if absent) for one run; refuse at once if another has it.

    The lock is an advisory ``flock`` on :data:`LOCK_NAME` inside it: the kernel drops it
    when the holder ends, however it ends, so a killed run never leaves a stale lock.
    Creating the file also proves the directory writable before any work starts.  A run that
    ends removes the file (a killed one leaves it, unlocked, for the next run to take).

    Raises
    ------
    FolderLockedError
        Another process holds the directory (its PID is named).
    OSError
        The directory cannot be created or written.
    """
    directory = Path(directory)
    directory.mkdir(parents=True, exist_ok=True)
    path = directory / LOCK_NAME
    while True:
        handle = open(path, "a+", encoding="ascii")
        try:
            fcntl.flock(handle, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            handle.seek(0)
            holder = handle.read().strip() or "unknown"
            handle.close()
            raise FolderLockedError(
                f"{directory} is in use by another run (PID {holder}): wait for it to finish,"
                " or give another output directory"
            ) from None
        # A run that ended removed the file between our open and our lock: what we hold is
        # no longer the folder's lock file, so open the one now there.
        if _same_file(handle, path):
            break
        handle.close()
    with handle:
        handle.truncate(0)
        handle.write(str(os.getpid()))
        handle.flush()
        try:
            yield directory
        finally:
            # Removed while still locked, so no other run can take a file about to vanish.
            path.unlink(missing_ok=True)
            fcntl.flock(handle, fcntl.LOCK_UN)


def _same_file(handle, path: Path) -> bool:
    """Whether the open ``handle`` is the file at ``path`` (not one removed since)."""
    try:
        return os.path.samestat(os.fstat(handle.fileno()), os.stat(path))
    except FileNotFoundError:
        return False


def encode_result(result: Any) -> str:
    """The stored text of one trial's result: canonical strict JSON (keys sorted).

    Raises
    ------
    TypeError
        ``result`` is not a mapping, or holds something that is not JSON-able.
    """
    if not isinstance(result, Mapping):
        raise TypeError(f"a trial must return a dict, got {type(result).__name__}")
    return json.dumps(json_value(result), sort_keys=True, allow_nan=False)


def study_key(**inputs: Any) -> str:
    """Fingerprint of a study's inputs, for :class:`TrialStore`.

    Parameters
    ----------
    **inputs
        Everything that changes the trials' results: the physical inputs, the name and
        version of the trial function, the seed.  Values must be JSON-able (numpy scalars and
        arrays are accepted; NaN and infinity read as ``null``, as everywhere in tiwfs's
        JSON, so pass them as strings where they must be told apart).

    Returns
    -------
    str
        A SHA-256 hex digest of the inputs as canonical JSON (keys sorted).

    Examples
    --------
    >>> study_key(seed=1, tilt=1e-6) == study_key(tilt=1e-6, seed=1)
    True
    """
    text = json.dumps(json_value(inputs), sort_keys=True, separators=(",", ":"), allow_nan=False)
    return hashlib.sha256(text.encode()).hexdigest()


class TrialStore:
    """Finished trials of one study, in an SQLite file: one row per trial index.

    Each :meth:`add` commits at once, so a trial that was added survives a kill of the
    process that added it.  The file records the study key it was made for and refuses to
    open for another one, so that a resumed run can't mix two studies.

    Parameters
    ----------
    path : str or Path
        The SQLite file; created (with its parent directory) if absent.
    study_key : str
        Identifies the study (e.g. :func:`study_key` of its inputs).  A new file records it;
        an existing one must hold the same key.

    Raises
    ------
    StudyMismatchError
        The file was made for another study.
    """

    def __init__(self, path: str | os.PathLike, study_key: str):
        if not isinstance(study_key, str) or not study_key:
            raise ValueError(f"study_key must be a non-empty string, got {study_key!r}")
        self.path = Path(path)
        self.study_key = study_key
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self._db = sqlite3.connect(self.path, timeout=30.0, isolation_level=None)
        try:
            self._setup()
        except sqlite3.DatabaseError as error:  # not SQLite, truncated, or tables not ours
            self._db.close()
            raise DamagedStoreError(self.path, str(error)) from None
        except BaseException:
            self._db.close()
            raise

    @classmethod
    def in_directory(cls, directory: str | os.PathLike, study_key: str) -> TrialStore:
        """The store ``DIRECTORY/trials.sqlite`` (see :data:`STORE_NAME`)."""
        return cls(Path(directory) / STORE_NAME, study_key)

    def _setup(self) -> None:
        db = self._db
        # WAL: a reader (a progress monitor, another shell) never blocks the writer, and a
        # commit survives the death of the process without an fsync per trial.
        db.execute("PRAGMA journal_mode=WAL")
        db.execute("PRAGMA synchronous=NORMAL")
        db.execute("BEGIN IMMEDIATE")
        try:
            db.execute("CREATE TABLE IF NOT EXISTS meta (name TEXT PRIMARY KEY, value TEXT)")
            db.execute(
                "CREATE TABLE IF NOT EXISTS trials (idx INTEGER PRIMARY KEY, result TEXT NOT"
                " NULL, seconds REAL, finished REAL NOT NULL)"
            )
            db.execute(
                "INSERT OR IGNORE INTO meta VALUES ('study_key', ?), ('format', ?)",
                (self.study_key, str(STORE_FORMAT)),
            )
            stored = dict(db.execute("SELECT name, value FROM meta"))
            db.execute("COMMIT")
        except BaseException:
            db.execute("ROLLBACK")
            raise
        if stored["study_key"] != self.study_key:
            raise StudyMismatchError(
                f"{self.path} holds the trials of another study (key {stored['study_key'][:16]}"
                f"..., not {self.study_key[:16]}...): use another directory for this study, or"
                " delete the file to start it again"
            )
        if stored["format"] != str(STORE_FORMAT):
            raise ValueError(
                f"{self.path}: store format {stored['format']}, this code reads {STORE_FORMAT}"
            )

    def close(self) -> None:
        """Close the database connection (the trials stay in the file)."""
        self._db.close()

    def __enter__(self) -> TrialStore:
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def __len__(self) -> int:
        return self._db.execute("SELECT COUNT(*) FROM trials").fetchone()[0]

    def __repr__(self) -> str:
        return f"TrialStore({str(self.path)!r}, {len(self)} trials)"

    def completed(self) -> set[int]:
        """Indices of the stored trials."""
        return {row[0] for row in self._db.execute("SELECT idx FROM trials")}

    def add(self, index: int, result: Mapping[str, Any], seconds: float | None = None) -> bool:
        """Store one finished trial and commit.

        Parameters
        ----------
        index : int
            Trial index (``>= 0``).
        result : dict
            JSON-able result (numpy scalars and arrays become numbers and lists, NaN and
            infinity ``null``).
        seconds : float, optional
            How long the trial took, kept for throughput reports.

        Returns
        -------
        bool
            True if stored; False if the index was already stored with the same result.

        Raises
        ------
        ValueError
            The index is already stored with a *different* result (the trial function is not
            deterministic in ``(index, rng)``).
        """
        index = int(index)
        if index < 0:
            raise ValueError(f"trial index must be >= 0, got {index}")
        return self.add_encoded(index, encode_result(result), seconds)

    def add_encoded(self, index: int, text: str, seconds: float | None = None) -> bool:
        """As :meth:`add`, for a result already encoded by :func:`encode_result`.

        The executors encode each result where the trial ran, so the parent stores the text
        it receives as it is.
        """
        try:
            self._db.execute(
                "INSERT INTO trials VALUES (?, ?, ?, ?)", (index, text, seconds, time.time())
            )
        except sqlite3.IntegrityError:
            (stored,) = self._db.execute(
                "SELECT result FROM trials WHERE idx = ?", (index,)
            ).fetchone()
            if stored != text:
                raise ValueError(
                    f"trial {index} is already stored with another result: the trial function"
                    " must depend on (index, rng, context) only"
                ) from None
            return False
        return True

    def items(self) -> list[tuple[int, dict]]:
        """``(index, result)`` of every stored trial, sorted by index."""
        rows = self._db.execute("SELECT idx, result FROM trials ORDER BY idx")
        items = []
        for index, text in rows:
            try:
                items.append((index, json.loads(text)))
            except (json.JSONDecodeError, TypeError) as error:  # an edited row
                raise DamagedStoreError(self.path, f"trial {index}: {error}") from None
        return items

    def results(self) -> list[dict]:
        """Results of the stored trials, sorted by index."""
        return [result for _, result in self.items()]

    def record_seed(self, seed: int) -> None:
        """Record the study's seed in a new store; check it in one that has one.

        Raises
        ------
        StudyMismatchError
            The store was made with another seed.
        """
        self._db.execute("INSERT OR IGNORE INTO meta VALUES ('seed', ?)", (str(seed),))
        (recorded,) = self._db.execute("SELECT value FROM meta WHERE name = 'seed'").fetchone()
        if recorded != str(seed):
            raise StudyMismatchError(
                f"{self.path} was made with seed {recorded}, not {seed}: use the same seed to"
                " resume"
            )
