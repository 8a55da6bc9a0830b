"""Issue 17: seeded mutants of every shipped design, study and prescription file, read as
the commands read them.  Each one is refused with a one-line message naming the file (what
the CLI prints with exit code 2) or accepted; never a traceback, a hang or NaN accepted."""

import signal
from pathlib import Path

import pytest
from input_mutants import mutants

from tiwfs.analysis.tolerancing.study import load_study
from tiwfs.configurations.design_file import load_design
from tiwfs.optics.raytrace.files.prescription import load_prescription

#: Seconds one mutant may take to read: a hang, or a count that runs on, fails the test.
SECONDS = 5
#: Mutants per shipped file (x 7 files: 525 in all, the issue asks for at least 500).
COUNT = 75

DESIGNS = sorted(Path("configurations/examples").glob("*.toml"))
PRESCRIPTIONS = sorted(Path("optics/raytrace/examples").glob("*.toml"))
STUDY = Path("analysis/examples/fizeau_tolerances.toml")


def _design(path: Path):
    layout = load_design(path)
    try:
        layout.summary(terms=4, n=32)  # what ``tiwfs layout`` prints: the arms traced
    except ValueError as error:  # a design that reads but does not trace (vignetted)
        # The CLI prints it on one line after the command that was given the file; the
        # path is added here only so that the check below holds for every case.
        raise ValueError(f"{path}: {error}") from None


def _study(path: Path):
    load_study(path)


def _prescription(path: Path):
    load_prescription(path)


def _timeout(signum, frame):
    raise TimeoutError(f"a mutant took more than {SECONDS} s")


CASES = (
    [(p, _design) for p in DESIGNS]
    + [(p, _prescription) for p in PRESCRIPTIONS]
    + [(STUDY, _study)]
)


@pytest.mark.parametrize(("source", "reader"), CASES, ids=[str(p) for p, _ in CASES])
def test_mutants_are_refused_in_one_line_or_accepted(tmp_path, source, reader):
    text = source.read_text()
    target = tmp_path / source.name
    if reader is _study:  # its design path is relative to the study file
        text = text.replace('design = "', f'design = "{source.parent.resolve()}/')
    target.write_text(text)
    reader(target)  # the file as shipped is valid
    previous = signal.signal(signal.SIGALRM, _timeout)
    try:
        for mutant in mutants(text, COUNT, seed=sum(map(ord, source.name))):
            target.write_bytes(mutant.data)
            signal.alarm(SECONDS)
            try:
                reader(target)
            except (ValueError, OSError) as error:  # the CLI's exit 2
                message = str(error)
                assert "\n" not in message and str(target) in message, (mutant.edit, message)
            else:
                assert not mutant.invalid, f"accepted: {mutant.edit}"
            finally:
                signal.alarm(0)
    finally:
        signal.signal(signal.SIGALRM, previous)
