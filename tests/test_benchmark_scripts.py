"""Every script in ``benchmarks/`` answers ``--help`` with its usage and does not run.

The scripts are found by glob, so that a new one is covered without a change here.  Each runs
in a fresh interpreter from the repository root, as its docstring says to run it; ``--help``
must print argparse's usage (and the docstring's first line) and exit 0 without starting the
benchmark, and a bad numeric argument must be refused by argparse (exit status 2, the
argument named) before any work.
"""

from __future__ import annotations

import ast
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
SCRIPTS = sorted((ROOT / "benchmarks").glob("*.py"))


def run(*arguments: str) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, *arguments], cwd=ROOT, capture_output=True, text=True, timeout=120
    )


def test_scripts_found():
    assert len(SCRIPTS) > 1


@pytest.mark.parametrize("script", SCRIPTS, ids=lambda path: path.name)
def test_help_prints_usage_and_exits(script):
    done = run(str(script.relative_to(ROOT)), "--help")
    assert done.returncode == 0, done.stderr
    assert done.stdout.lower().startswith("usage:"), done.stdout[:500]
    # The description is the docstring (its first line at least), wrapped or not.
    first = ast.get_docstring(ast.parse(script.read_text(encoding="utf-8"))).splitlines()[0]
    assert " ".join(first.split()) in " ".join(done.stdout.split())


@pytest.mark.parametrize(
    ("script", "value", "name"),
    [
        ("bench_forward.py", "0", "rounds"),
        ("bench_raytrace.py", "1.5", "rounds"),
        ("calibration_noise.py", "0", "photons"),
    ],
)
def test_bad_number_is_refused_by_name(script, value, name):
    done = run(f"benchmarks/{script}", value)
    assert done.returncode == 2, done.stdout + done.stderr
    assert f"argument {name}:" in done.stderr
    assert repr(value) in done.stderr  # the value refused, with its limit
    assert done.stdout == ""
