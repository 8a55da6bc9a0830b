"""Plain and deconvolved retrieval on HCIPy's frames (issue 22's table; a script).

Run from the repository root (HCIPy comes with the test extra)::

    python benchmarks/bench_hcipy_frames.py [--n 1024]

The frames come from ``tests/hcipy_frames.py``: HCIPy draws the two-arm pupil on its own
2.3 mm grid and propagates it by its own matrix Fourier transform onto an even detector grid
(axis between pixels), on a geometry unrelated to ``tiwfs simulate``'s: R = 0.3 m,
r = 0.035 m, B = 1.13 m, lambda = 0.8 um, F = 12 m, 1.61 um pixels (a 5.8 mm pupil pixel on
1024 pixels), Zernike Noll 4 = 0.07, 6 = -0.09, 8 = 0.06, 12 = 0.04 waves.  Each row gives
the error RMS (waves) against that analytic WFE over the support (full) and over its part
farther than r from its edge (inner), of the plain method and of the deconvolution with
default options, whether the deconvolution fell back to the plain map, and its cost (ms):
the retriever's first frame (the model choice and the self-calibration included) and the
next one (the same frame again: the kept model and kernel).
"""

from __future__ import annotations

import argparse
import sys
import time
import warnings
from dataclasses import replace
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))
import hcipy_frames  # noqa: E402
from hcipy_frames import HcipySetup, retriever  # noqa: E402

ROWS = (
    ("binary apertures", {"supersample": 1}),
    ("supersampled apertures (4x)", {}),
    ("central obscuration + 4 spiders", {"aperture": "obscured"}),
    ("hexagonal segments (7)", {"aperture": "hexagonal"}),
    ("10 % band (5 wavelengths)", {"band": 0.1}),
    ("pixel-integrated detector (4x finer, binned)", {"pixel_fine": 4}),
    ("supersampled, 1e9 photons", {"photons": 1e9}),
    ("obscured + spiders, 1e9 photons", {"aperture": "obscured", "photons": 1e9}),
    ("pixel-integrated, 1e9 photons", {"pixel_fine": 4, "photons": 1e9}),
)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--n", type=int, default=1024, help="detector pixels per side")
    args = parser.parse_args()
    scale = 1024 / args.n  # the same pupil pixel on a smaller detector: coarser PSF sampling
    print(
        "| frame | plain full / inner | deconvolve full / inner | fell back | "
        "ms, first frame / next |"
    )
    print("|---|---|---|---|---|")
    for label, changes in ROWS:
        setup = replace(HcipySetup(n=args.n, pitch=HcipySetup.pitch * scale), **changes)
        frame = hcipy_frames.frame(setup)
        cells = []
        for method in ("plain", "deconvolve"):
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                solver = retriever(setup, method)
                start = time.perf_counter()
                result = solver.retrieve(frame)
                first = 1e3 * (time.perf_counter() - start)
                start = time.perf_counter()
                solver.retrieve(frame)
                later = 1e3 * (time.perf_counter() - start)
            full, inner = hcipy_frames.errors(result, setup)
            cells.append(f"{full:.4f} / {inner:.4f}")
        fell = "yes" if result.fell_back else "no"
        print(
            f"| {label} | {cells[0]} | {cells[1]} | {fell} | {first:.0f} / {later:.0f} |",
            flush=True,
        )


if __name__ == "__main__":
    main()
