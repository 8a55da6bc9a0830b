"""The sensor's retrieval error as a reference-lens objective (``quantity = "retrieval_error"``).

Truths: the Fourier engine itself (noiseless, the plain method), run on the written designs
at every band wavelength, not the surrogate the optimiser used; the engine's linearity in a
small reference phase (a probe at twice the calibration amplitude).
"""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from tiwfs.analysis.cli import main
from tiwfs.analysis.optimization.design.retrieval import PROBE, engine_response
from tiwfs.analysis.tolerancing.criterion import Evaluator, Settings
from tiwfs.configurations.design_file import load_design

ROOT = Path(__file__).resolve().parents[4]
STUDY = ROOT / "analysis/examples/optimize_achromat.toml"
BAND = (600e-9, 625e-9, 650e-9, 675e-9, 700e-9)
ENGINE = Settings(n=512, pupil_samples=64, method="plain")


def optimised(tmp_path: Path, objective: str) -> Path:
    """The shipped study (its better glass pair only) with ``objective``; the design file."""
    text = STUDY.read_text().replace("../../configurations", str(ROOT / "configurations"))
    text = text.replace('glass_pairs = [["N-BK7", "F2"], ["N-BK7", "N-SF11"]]',
                        'glass_pairs = [["N-BK7", "N-SF11"]]')  # fmt: skip
    if objective != "rms_wfe":
        text = text.replace(
            'quantity = "rms_wfe"\nremoved = ["piston"]', f'quantity = "{objective}"'
        )
    path = tmp_path / f"{objective}.toml"
    path.write_text(text)
    out = tmp_path / objective
    assert main(["optimize", str(path), "--out", str(out)]) == 0
    return out / "design.toml"


def engine_errors(design: Path) -> tuple[np.ndarray, np.ndarray]:
    """The engine's retrieval error and the reference arm's RMS WFE at each band wavelength."""
    layout = load_design(design)
    errors, wfe = [], []
    for wavelength in BAND:
        seen = layout.at_wavelength(wavelength)
        errors.append(Evaluator(seen, ENGINE).evaluate(seen)["rms"])
        wfe.append(seen.summary(terms=4, n=16)["reference"]["rms_wfe"])
    return np.array(errors), np.array(wfe)


@pytest.fixture(scope="module")
def designs(tmp_path_factory) -> dict[str, Path]:
    """The written designs of both objectives."""
    tmp_path = tmp_path_factory.mktemp("retrieval")
    return {o: optimised(tmp_path, o) for o in ("rms_wfe", "retrieval_error")}


def test_the_retrieval_error_optimum_retrieves_better_than_the_rms_optimum(designs):
    """Defocus of the reference arm reaches the retrieved map about twice as strongly as its
    spherical aberration: minimising the retrieval error trades one for the other.  The
    engine, recomputing each written design at the five band wavelengths, finds the
    retrieval-error optimum's band RMS lower (79.9 against 80.2 pm here) while the RMS-WFE
    optimum keeps the lower reference-arm RMS WFE: two different optima."""
    by_rms, by_retrieval = (engine_errors(designs[o]) for o in ("rms_wfe", "retrieval_error"))

    def band(values: np.ndarray) -> float:
        return float(np.sqrt(np.mean(values**2)))

    assert band(by_retrieval[0]) < band(by_rms[0])
    assert band(by_rms[1]) <= band(by_retrieval[1]) * (1 + 1e-6)
    assert band(by_retrieval[1]) < 6.3e-9  # the bound holds for both


def test_the_engine_response_is_that_of_a_linear_map_of_the_reference_phase(designs):
    """On the optimised design (1.4 nm of reference-arm WFE at 650 nm) ``G`` from probes at
    +-20 nm predicts the engine's error at 40 nm of each mode to 10 % (the linear regime), is
    symmetric positive semi-definite, and weighs defocus more than spherical aberration."""
    seen = load_design(designs["rms_wfe"]).at_wavelength(650e-9)
    response = engine_response(seen)
    assert np.allclose(response, response.T)
    assert np.linalg.eigvalsh(response).min() > -1e-3 * np.abs(response).max()
    assert response[0, 0] > 2 * response[1, 1]

    def error(terms: dict) -> float:
        return Evaluator(seen, replace(ENGINE, reference_arm_aberration=terms)).evaluate(seen)[
            "rms"
        ]

    base = error({})
    for k, mode in enumerate((4, 11, 22)):
        measured = np.sqrt((error({mode: 2 * PROBE}) ** 2 + error({mode: -2 * PROBE}) ** 2) / 2)
        predicted = np.sqrt(base**2 + (2 * PROBE) ** 2 * response[k, k])
        assert measured == pytest.approx(predicted, rel=0.1)


def test_retrieval_error_is_for_the_reference_lens(tmp_path, capsys):
    text = (ROOT / "analysis/examples/optimize_m2.toml").read_text()
    text = text.replace(
        'quantity = "rms_wfe"\nremoved = ["piston"]', 'quantity = "retrieval_error"'
    )
    path = tmp_path / "study.toml"
    path.write_text(text.replace("../../configurations", str(ROOT / "configurations")))
    assert main(["optimize", str(path), "--out", str(tmp_path / "out")]) != 0
    assert "arm = 'reference_lens'" in capsys.readouterr().err
