"""Issue 17: a study never loses or corrupts its data, and fails before its first analysis
when its folder, its store or its runner options are bad."""

import os
import sqlite3
import time

import pytest
from test_study import write

from tiwfs.analysis.cli import main
from tiwfs.analysis.execution.store import LOCK_NAME, DamagedStoreError, TrialStore, lock_folder
from tiwfs.analysis.reporting.report import write_atomically
from tiwfs.analysis.tolerancing import run


@pytest.fixture
def no_analysis(monkeypatch):
    """Any analysis that starts fails the test (not with exit 2: with a traceback)."""

    def forbidden(*args, **kwargs):
        raise AssertionError("an analysis ran before the study was checked")

    monkeypatch.setattr(run, "sensitivity", forbidden)
    monkeypatch.setattr(run, "run_trials", forbidden)


def tolerance(tmp_path, capsys, *options):
    start = time.monotonic()
    code = main(["tolerance", str(write(tmp_path)), "--out", str(tmp_path / "out"), *options])
    err = capsys.readouterr().err
    assert time.monotonic() - start < 5  # at once, not after the analyses
    return code, err


def test_a_locked_folder_is_refused_at_once(tmp_path, capsys, no_analysis):
    with lock_folder(tmp_path / "out"):
        code, err = tolerance(tmp_path, capsys)
    assert code == 2 and err.count("\n") == 1
    assert f"{tmp_path / 'out'} is in use by another run (PID " in err
    with lock_folder(tmp_path / "out"):  # released when its holder is done
        pass


def test_a_finished_run_removes_its_lock_file_and_a_stale_one_is_taken(tmp_path):
    out = tmp_path / "out"
    out.mkdir()
    (out / LOCK_NAME).write_text("12345")  # what a killed run leaves: the file, unlocked
    with lock_folder(out):
        assert (out / LOCK_NAME).read_text() == str(os.getpid())
    assert not (out / LOCK_NAME).exists()


@pytest.mark.parametrize("damage", ["garbage", "truncated"])
def test_a_damaged_store_names_the_file_and_what_to_do(tmp_path, capsys, no_analysis, damage):
    path = tmp_path / "out" / "trials.sqlite"
    TrialStore(path, "some study").close()
    data = path.read_bytes()
    path.write_bytes(b"not a database " * 100 if damage == "garbage" else data[:200])
    code, err = tolerance(tmp_path, capsys)
    assert code == 2 and err.count("\n") == 1
    assert f"{path}: damaged trial store" in err and f"mv {path} {path}.damaged" in err


def test_an_edited_row_names_the_file_and_the_trial(tmp_path):
    path = tmp_path / "trials.sqlite"
    with TrialStore(path, "k") as store:
        store.add(0, {"x": 1.0})
        store.add(3, {"x": 2.0})
    with sqlite3.connect(path) as db:
        db.execute("UPDATE trials SET result = '{bad' WHERE idx = 3")
    with TrialStore(path, "k") as store:
        with pytest.raises(DamagedStoreError, match=rf"{path}: damaged trial store \(trial 3: "):
            store.results()


@pytest.mark.parametrize(
    ("options", "message"),
    [
        (["--scheduler", "bogus"], "scheduler must be None/'local', 'serial' or a dask address"),
        (["--scheduler", "tcp://127.0.0.1:1"], "could not reach the dask scheduler at tcp://"),
        (["--scheduler", "tcp://127.0.0.1:1", "--workers", "2"], "workers= is for the local"),
        (["--scheduler", "tcp://127.0.0.1:port"], "tcp://127.0.0.1:port"),
    ],
)
def test_bad_runner_options_fail_before_any_analysis(tmp_path, capsys, no_analysis, options,
                                                     message):  # fmt: skip
    code, err = tolerance(tmp_path, capsys, *options)
    assert code == 2 and err.count("\n") == 1 and message in err


def test_outputs_are_replaced_whole_and_get_the_usual_mode(tmp_path):
    path = tmp_path / "results.json"
    path.write_text("old")
    write_atomically(path, "new\n")
    assert path.read_text() == "new\n"
    assert [p.name for p in tmp_path.iterdir()] == ["results.json"]  # no temporary left
    assert path.stat().st_mode & 0o777 == 0o666 & ~_umask()


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask
