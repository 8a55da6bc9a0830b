"""The checks docs/noise.md quotes, rerun (a script, not a test): noise correlation and saturation.

Run from the repository root::

    python benchmarks/noise_page_checks.py

1. **Noise correlation between map pixels** (docs/noise.md §1.3).  The noiseless frames of the
   paper's cases 1 and 3 (:func:`tiwfs.analysis.paper.cases.simulate_case`) scaled to 10^9
   photons, 30 Poisson draws each (seeds 0 to 29, photon noise only), each retrieved by the
   plain method with the case's support.  The noise map of a draw is its WFE minus the mean
   WFE of the 30 draws; the script prints the correlation coefficient of the noise between
   map pixels 1 and 10 apart along x, over the pupil pixels of every draw.
2. **Saturation** (docs/noise.md §2).  ``tiwfs simulate --n 256 --pupil-samples 40
   --zernike 4=0.05`` with the default detector, noiseless and at ``--photons 1e6``,
   ``--photons 1e8`` and ``--magnitude 0``, each then ``tiwfs retrieve``: the photons, the
   saturated pixels (NSATUR) and the retrieved WFE, waves RMS.
"""

from __future__ import annotations

import contextlib
import io
import json
import sys
import tempfile
import time
import warnings
from dataclasses import replace
from pathlib import Path

import numpy as np
from astropy.io import fits

from tiwfs.analysis.bench.arguments import script_parser
from tiwfs.analysis.cli import main
from tiwfs.analysis.paper.cases import CASES, simulate_case
from tiwfs.optics.retrieval.retriever import Retriever

PHOTONS = 1e9
DRAWS = 30
LAGS = (1, 10)


def noise_correlation(case) -> dict[int, float]:
    """Correlation of the plain retrieval's noise between pixels ``LAGS`` apart along x."""
    truth, _, frame = simulate_case(case)
    retriever = Retriever.for_frame(frame, support=truth.aperture)
    expected = frame.data / frame.data.sum() * PHOTONS
    maps = []
    for seed in range(DRAWS):
        counts = np.random.default_rng(seed).poisson(expected).astype(float)
        maps.append(retriever.retrieve(replace(frame, data=counts)).wfe)
    maps = np.array(maps)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)  # all-NaN columns outside the pupil
        noise = maps - np.nanmean(maps, axis=0)
    correlation = {}
    for lag in LAGS:
        left, right = noise[:, :, :-lag], noise[:, :, lag:]
        both = np.isfinite(left) & np.isfinite(right)
        correlation[lag] = float(np.corrcoef(left[both], right[both])[0, 1])
    return correlation


def saturation_rows(folder: Path) -> list[tuple[str, float | None, int, float]]:
    """(options, photons, NSATUR, retrieved RMS waves) of each saturation run."""
    rows = []
    base = ["--n", "256", "--pupil-samples", "40", "--zernike", "4=0.05"]
    for label, options in (
        ("noiseless", []),
        ("--photons 1e6", ["--photons", "1e6"]),
        ("--photons 1e8", ["--photons", "1e8"]),
        ("--magnitude 0", ["--magnitude", "0"]),
    ):
        frame = folder / f"{len(rows)}.fits"
        printed, warned = io.StringIO(), io.StringIO()
        with contextlib.redirect_stdout(warned), contextlib.redirect_stderr(warned):
            # The saturation warnings are the point of the run, not of its table.
            assert main(["simulate", "--out", str(frame), *base, *options, "--seed", "1"]) == 0
        with contextlib.redirect_stdout(printed), contextlib.redirect_stderr(warned):
            assert main(["retrieve", str(frame), "--json"]) == 0
        summary = json.loads(printed.getvalue())
        header = fits.getheader(frame)
        rows.append((label, header.get("PHOTONS"), header.get("NSATUR", 0),
                     summary["rms_waves"]))  # fmt: skip
    return rows


def main_script() -> int:
    start = time.perf_counter()
    print(f"1. Noise correlation, plain retrieval, {PHOTONS:g} photons, {DRAWS} draws")
    print(f"{'case':>6}  " + "  ".join(f"{lag:>2} px apart" for lag in LAGS))
    for case in (CASES[0], CASES[2]):
        correlation = noise_correlation(case)
        print(f"{case.number:>6}  " + "  ".join(f"{correlation[lag]:>11.2f}" for lag in LAGS))
    print(
        "\n2. Saturation: 256^2 frame, 40-pixel pupil, 0.05 wave RMS of defocus, default detector"
    )
    print(f"{'options':>15}  {'photons':>9}  {'NSATUR':>6}  {'retrieved RMS [waves]':>21}")
    with tempfile.TemporaryDirectory() as folder:
        for label, photons, saturated, rms in saturation_rows(Path(folder)):
            count = "-" if photons is None else f"{photons:.3g}"
            print(f"{label:>15}  {count:>9}  {saturated:>6}  {rms:>21.3f}")
    print(f"\n{time.perf_counter() - start:.0f} s on this machine")
    return 0


if __name__ == "__main__":
    script_parser(__doc__).parse_args()  # no arguments; --help: the docstring
    sys.exit(main_script())
