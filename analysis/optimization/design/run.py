"""``tiwfs optimize`` for studies of kind ``"design"`` (:func:`run_study`): read the study and
run it by its source: the intermediate layout's reference lens
(:mod:`~tiwfs.analysis.optimization.design.reference_lens`), a layout's degrees of freedom
(:mod:`~tiwfs.analysis.optimization.design.layout`) or a ``tiwfs trace`` prescription
(:mod:`~tiwfs.analysis.optimization.design.prescription`).
"""

from __future__ import annotations

import time
from pathlib import Path
from typing import Any

from tiwfs.analysis.optimization.design.layout import run_layout_study
from tiwfs.analysis.optimization.design.prescription import run_prescription_study
from tiwfs.analysis.optimization.design.reference_lens import run_reference_lens_study
from tiwfs.analysis.optimization.design.solve import Progress
from tiwfs.analysis.optimization.design.study import LAYOUT_ARMS, PRESCRIPTION, parse_design_study
from tiwfs.analysis.optimization.solver.outcome import OptimizationOutcome


def run_study(
    study: Any,
    study_path: str | Path,
    out_dir: str | Path,
    *,
    compare: str | None = None,
    progress: Progress | None = None,
) -> OptimizationOutcome:
    """Run a ``design`` study (``study``: its parsed TomlDocument); write DIR/design.toml (or
    DIR/prescription.toml) and DIR/report.html; return the solve's outcome."""
    started = time.perf_counter()
    spec = parse_design_study(study, Path(study_path))
    out = Path(out_dir)
    if spec.arm in LAYOUT_ARMS:
        return run_layout_study(spec, out, compare=compare, progress=progress)
    if spec.arm == PRESCRIPTION:
        return run_prescription_study(spec, out, compare=compare, progress=progress)
    return run_reference_lens_study(spec, out, compare=compare, progress=progress, started=started)
