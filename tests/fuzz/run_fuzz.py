"""A fresh fuzz run of ``tiwfs`` (issue 17's acceptance): seeded mutants of the shipped
designs, prescriptions and study, of a FITS frame and of command lines, each run through the
command that reads it, in this process.  Prints the counts per family and every case that
broke the rule: exit 0, or exit 2 with one message line; never a traceback, a hang, or an
input marked invalid accepted.

Run with ``tests/fuzz`` on the path for the generators; the mutants run in a scratch folder,
so nothing they write lands in the repository::

    PYTHONPATH=tests/fuzz python tests/fuzz/run_fuzz.py --seed 5 --count 100

``--count`` mutants per design and prescription file, per FITS and command-line family, and
a tenth of it of the (slower, end-to-end) study runs.
"""

from __future__ import annotations

import argparse
import contextlib
import io
import signal
import sys
import tempfile
from collections import Counter
from pathlib import Path

import test_fuzz_fits
import test_fuzz_tolerance
from input_mutants import mutants
from option_mutants import option_mutants

from tiwfs.analysis.cli import main

#: Seconds one mutant may take before it counts as a hang.
SECONDS = 30
ROOT = Path(__file__).resolve().parents[2]


def _alarm(signum, frame):
    raise TimeoutError


def run_one(argv: list[str]) -> tuple[str, str]:
    """``(outcome, stderr)`` of one command: ``ok``, ``refused`` (exit 2, one message line)
    or ``BROKEN`` (anything else: a traceback, a hang, a multi-line error)."""
    err = io.StringIO()
    signal.alarm(SECONDS)
    try:
        with contextlib.redirect_stderr(err), contextlib.redirect_stdout(io.StringIO()):
            code = main(argv)
    except SystemExit as exit_:  # argparse's usage errors
        code = exit_.code
    except BaseException as error:  # noqa: BLE001 -- a traceback is what the fuzz looks for
        return "BROKEN", f"{type(error).__name__}: {error}"
    finally:
        signal.alarm(0)
    lines = [line for line in err.getvalue().splitlines() if not line.startswith("(see ")]
    messages = [line for line in lines if "warning:" not in line]
    if code == 0:
        return "ok", ""
    if code == 2 and len(messages) == 1 and "Traceback" not in err.getvalue():
        return "refused", messages[0]
    return "BROKEN", err.getvalue()


def file_cases(seed: int, count: int, tmp: Path):
    """``(family, edit, invalid, argv)`` of the mutated TOML files, each written to ``tmp``."""
    commands = {"configurations/examples": ["layout", "--terms", "4"],
                "optics/raytrace/examples": ["trace", "--terms", "4"]}  # fmt: skip
    for folder, (command, *options) in commands.items():
        for source in sorted((ROOT / folder).glob("*.toml")):
            text = source.read_text()
            for k, mutant in enumerate(mutants(text, count, seed + len(source.name))):
                path = tmp / f"{source.stem}-{k}.toml"
                path.write_bytes(mutant.data)
                yield command, mutant.edit, mutant.invalid, [command, str(path), *options]
    for k, mutant in enumerate(mutants(test_fuzz_tolerance.STUDY, max(1, count // 10), seed)):
        path = tmp / f"study-{k}.toml"
        path.write_bytes(mutant.data)
        argv = ["tolerance", str(path), "--out", str(tmp / f"out{k}"), "--scheduler", "serial",
                "--quiet"]  # fmt: skip
        yield "tolerance", mutant.edit, mutant.invalid, argv


def other_cases(seed: int, count: int, tmp: Path):
    """``(family, edit, invalid, argv)`` of the FITS frames and the command lines."""
    frame = tmp / "frame.fits"
    options = ["--n", "64", "--pupil-samples", "8", "--obscuration", "0.2", "--spiders", "3",
               "--spider-width", "0.01", "--photons", "1e8", "--seed", "1"]  # fmt: skip
    assert main(["simulate", "--out", str(frame), *options]) == 0
    for k, (data, edit) in enumerate(test_fuzz_fits.mutants(frame.read_bytes(), count, seed)):
        path = tmp / f"mutant-{k}.fits"
        path.write_bytes(data)
        yield "retrieve", edit, False, ["retrieve", str(path)]
    (tmp / "notes.txt").write_text("a text file")
    for argv in option_mutants(count, seed):
        argv = [word.format(tmp=tmp, frame=frame, root=ROOT) for word in argv]
        yield "options", " ".join(argv[1:]), False, argv


def main_fuzz(seed: int, count: int, accepted: bool = False) -> int:
    """Run every family; print the counts and the broken cases (``accepted``: and the
    accepted ones, to review by eye); 1 if any broke."""
    tally: Counter = Counter()
    broken, passed = [], []
    previous = signal.signal(signal.SIGALRM, _alarm)
    with tempfile.TemporaryDirectory() as folder, contextlib.chdir(folder):
        # From the scratch folder: what a mutant writes at a relative path lands there.
        tmp = Path(folder)
        for family, edit, invalid, argv in [*file_cases(seed, count, tmp),
                                            *other_cases(seed, count, tmp)]:  # fmt: skip
            outcome, message = run_one(argv)
            if outcome == "ok" and invalid:
                outcome, message = "BROKEN", "accepted although invalid"
            tally[family, outcome] += 1
            if outcome == "BROKEN":
                broken.append(f"{family}: {edit}: {message.strip()}")
            elif outcome == "ok":
                passed.append(f"accepted {family}: {' '.join(argv[1:2])}: {edit}")
    signal.signal(signal.SIGALRM, previous)
    families = sorted({family for family, _ in tally})
    for family in families:
        counts = {outcome: tally[family, outcome] for outcome in ("ok", "refused", "BROKEN")}
        print(f"{family:<10} {sum(counts.values()):>5} mutants: {counts}")
    print(f"total      {sum(tally.values()):>5} mutants, {len(broken)} broken")
    print("\n".join(broken + passed * accepted))
    return 1 if broken else 0


if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seed", type=int, default=5)
    parser.add_argument("--count", type=int, default=100)
    parser.add_argument("--accepted", action="store_true", help="list the accepted mutants")
    args = parser.parse_args()
    sys.exit(main_fuzz(args.seed, args.count, args.accepted))
