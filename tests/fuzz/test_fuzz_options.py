"""Issue 17, command-line side: seeded mutants of small valid ``tiwfs`` command lines (one to
three options given adversarial values).  Each ends with exit 0, or exit 2 and one message
line (argparse's usage errors add only the ``--help`` hint); never a traceback or a hang."""

import signal
from pathlib import Path

import pytest
from option_mutants import option_mutants

from tiwfs.analysis.cli import main

#: Seconds one command may take: a hang, or a count that runs on, fails the test.
SECONDS = 20
#: Command lines run (most are refused by the parser in microseconds).
COUNT = 150
ROOT = Path(__file__).resolve().parents[2]


def _timeout(signum, frame):
    raise TimeoutError(f"a command took more than {SECONDS} s")


def _exit_code(argv) -> int:
    try:
        return main(argv)
    except SystemExit as exit_:  # argparse's usage errors
        return exit_.code


@pytest.fixture
def frame(tmp_path):
    path = tmp_path / "frame.fits"
    assert main(["simulate", "--out", str(path), "--n", "128", "--pupil-samples", "24"]) == 0
    return path


def test_mutated_command_lines_run_or_are_refused_in_one_line(tmp_path, frame, capsys, monkeypatch):
    # From the scratch folder: what a mutant writes at a relative path lands there.
    monkeypatch.chdir(tmp_path)
    (tmp_path / "notes.txt").write_text("a text file")
    previous = signal.signal(signal.SIGALRM, _timeout)
    try:
        for argv in option_mutants(COUNT, seed=2026):
            argv = [word.format(tmp=tmp_path, frame=frame, root=ROOT) for word in argv]
            capsys.readouterr()
            signal.alarm(SECONDS)
            try:
                code = _exit_code(argv)
            finally:
                signal.alarm(0)
            err = capsys.readouterr().err
            assert code in (0, 2), (argv, code, err)
            if code == 2:
                lines = [line for line in err.splitlines() if not line.startswith("(see ")]
                assert len(lines) == 1 and lines[0].startswith(f"tiwfs {argv[0]}: error: "), (
                    argv,
                    err,
                )
                assert "Errno" not in err and "Traceback" not in err, (argv, err)
    finally:
        signal.signal(signal.SIGALRM, previous)
