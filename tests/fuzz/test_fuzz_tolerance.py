"""Issue 17, end to end: seeded mutants of a small study file run through ``tiwfs tolerance``
(serial, two trials on 128 x 128 frames).  Each ends with exit 0, or exit 2 and one message
line naming the study or its design, before any analysis has run; never a traceback or a
hang, and nothing invalid accepted."""

import signal
from pathlib import Path

from input_mutants import mutants

from tiwfs.analysis.cli import main

#: Seconds one run may take: a hang, or a setting that allocates without end, fails the test.
SECONDS = 30
#: Mutants run (each a study of two trials, about a second of CPU when valid).
COUNT = 12
# From this file, not the working folder: tests/fuzz/run_fuzz.py runs from a scratch folder.
DESIGN = Path(__file__).resolve().parents[2] / "configurations/examples/fizeau_0p5m.toml"
STUDY = f"""name = "fuzz"
design = "{DESIGN}"
seed = 3
trials = 2
criterion = "rms"
spec = "6 nm"
budget = "3 nm"
compensators = ["delay"]
analyses = ["sensitivity", "monte_carlo"]

[settings]
n = 128
pupil_samples = 24
method = "plain"

[reference_aberration]
5 = "25 nm"

[[tolerance]]
name = "m2_decenter_x"
value = "20 um"
distribution = "normal"

[[tolerance]]
name = "m2_despace"
value = "50 um"
distribution = "truncated"
"""


def _timeout(signum, frame):
    raise TimeoutError(f"a study took more than {SECONDS} s")


def test_mutated_studies_run_or_are_refused_in_one_line(tmp_path, capsys):
    study = tmp_path / "study.toml"
    previous = signal.signal(signal.SIGALRM, _timeout)
    try:
        for number, mutant in enumerate(mutants(STUDY, COUNT, seed=17)):
            study.write_bytes(mutant.data)
            out = tmp_path / f"out{number}"
            capsys.readouterr()
            signal.alarm(SECONDS)
            try:
                code = main(["tolerance", str(study), "--out", str(out), "--scheduler", "serial",
                             "--quiet"])  # fmt: skip
            finally:
                signal.alarm(0)
            err = capsys.readouterr().err
            assert code in (0, 2), (mutant.edit, code, err)
            if code == 2:
                assert err.startswith("tiwfs tolerance: error: "), (mutant.edit, err)
                assert err.count("\n") == 1 and (str(study) in err or str(DESIGN) in err), (
                    mutant.edit,
                    err,
                )
                # Refused before any analysis: no report, no trial store.
                assert not (out / "report.html").exists() and not (out / "trials.sqlite").exists()
            else:
                assert not mutant.invalid, f"accepted: {mutant.edit}"
                assert (out / "report.html").is_file()
    finally:
        signal.signal(signal.SIGALRM, previous)
