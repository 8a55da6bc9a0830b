"""Reference calibration under photon noise (a script, not a test).

Run from the repository root::

    .venv/bin/python benchmarks/calibration_noise.py [PHOTONS ...]

The frame is the one of ``tests/optics/retrieval/reference/test_calibration.py``: a 256 x 256
frame, a 40-pixel pupil with a Zernike WFE, and a true reference 2 % larger than the header
says, 0.3 / 0.14 pixel off and tilted by 0.05 wave across its diameter, sampled as exact
pixel-area fractions.  For each photon count (default 1e10, 1e9, 1e8) and three Poisson draws,
:func:`tiwfs.optics.retrieval.reference.calibration.calibrate_reference` fits the reference, and
the WFE error (waves RMS over the whole pupil) is printed for the calibrated deconvolution, the
deconvolution given the true reference (the best a calibration can do), the nominal reference
and the plain method.  docs/methods.md §2.6 quotes its output.
"""

from __future__ import annotations

import argparse
import importlib.util
import time
from dataclasses import replace
from pathlib import Path

import numpy as np

from tiwfs.analysis.bench.arguments import script_parser
from tiwfs.optics.retrieval.reference.calibration import calibrate_reference
from tiwfs.optics.retrieval.retriever import Retriever

SEEDS = 3
# The frame and its truth come from the test that pins the noiseless calibration.
_spec = importlib.util.spec_from_file_location(
    "test_calibration",
    Path(__file__).resolve().parents[1] / "tests/optics/retrieval/reference/test_calibration.py",
)
calibration_test = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(calibration_test)
PIXEL = calibration_test.PIXEL
error_waves = calibration_test._error  # whole-pupil WFE error of a retrieval, waves RMS


def photon_count(text: str) -> float:
    """The argument type of a photon count: a number > 0 (``inf``: the noiseless frame)."""
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number, got {text!r}") from None
    if not value > 0:  # NaN too
        raise argparse.ArgumentTypeError(f"{text!r} is not > 0")
    return value


def parse_arguments(argv: list[str] | None = None) -> argparse.Namespace:
    """The command line (``--help`` prints the docstring above)."""
    parser = script_parser(__doc__)
    parser.add_argument(
        "photons",
        nargs="*",
        type=photon_count,
        default=[1e10, 1e9, 1e8],
        help="photon counts, each > 0; inf: the noiseless frame (default 1e10 1e9 1e8)",
    )
    return parser.parse_args(argv)


def main(photon_counts: list[float]) -> None:
    frame, truth, slope = calibration_test.mismatched_frame()
    sampling = frame.sampling
    clean = frame.data / frame.data.sum()
    frame = replace(frame, data=clean)
    header = (
        f"{'photons':>8} {'seed':>4} {'centre px':>10} {'radius':>9} {'slope':>7} {'solves':>6} "
        f"{'s':>5} | {'calibrated':>10} {'true ref':>9} {'nominal':>8} {'plain':>6} (lambda/x)"
    )
    print(header)
    for photons in photon_counts:
        for seed in range(SEEDS):
            if np.isinf(photons):  # the noiseless frame, once
                if seed:
                    break
                counts = clean
            else:
                counts = np.random.default_rng(seed).poisson(clean * photons).astype(np.float64)
            noisy = replace(frame, data=counts)
            start = time.perf_counter()
            calibration = calibrate_reference(noisy)
            seconds = time.perf_counter() - start
            offset = np.subtract(calibration.geometry.baseline_vector, truth.baseline_vector)
            radius_error = calibration.geometry.reference_radius / truth.reference_radius - 1
            slope_error = calibration.reference_tilt[0] / slope - 1
            best = Retriever(
                truth, sampling, "deconvolve", oversample="exact", reference_tilt=(slope, 0.0)
            )
            errors = [
                error_waves(calibration.retriever(noisy).retrieve(noisy)),
                error_waves(best.retrieve(noisy)),
                error_waves(
                    Retriever.for_frame(noisy, "deconvolve", oversample="exact").retrieve(noisy)
                ),
                error_waves(Retriever.for_frame(noisy).retrieve(noisy)),
            ]
            print(
                f"{photons:8.0e} {seed:4d} {np.abs(offset).max() / PIXEL:10.4f} "
                f"{radius_error:+9.1e} {slope_error:+7.1%} {calibration.evaluations:6d} "
                f"{seconds:5.1f} | "
                + " ".join(f"{1 / e:>{w}.0f}" for e, w in zip(errors, (10, 9, 8, 6), strict=True))
            )


if __name__ == "__main__":
    main(parse_arguments().photons)
