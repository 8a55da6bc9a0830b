"""Helpers of the optimisation tests: a shipped study written to a scratch folder with its
source path made absolute, and ``tiwfs optimize`` run on it."""

from __future__ import annotations

import json
from pathlib import Path

from tiwfs.analysis.cli import main


def write_study(tmp_path: Path, text: str, relative: str, source: Path) -> Path:
    """``text`` as ``tmp_path/optimize.toml``, its ``relative`` source path replaced by
    ``source`` (the study then runs from any folder)."""
    path = tmp_path / "optimize.toml"
    path.write_text(text.replace(relative, str(source)))
    return path


def run_study(tmp_path: Path, text: str, relative: str, source: Path) -> dict:
    """``tiwfs optimize`` on the written study (it must succeed); its ``results.json``."""
    out = tmp_path / "out"
    path = write_study(tmp_path, text, relative, source)
    assert main(["optimize", str(path), "--out", str(out)]) == 0
    return json.loads((out / "results.json").read_text())
