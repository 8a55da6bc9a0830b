"""What the self-calibration costs on the Table 1 frames (a script; issue 22).

Run from the repository root::

    python benchmarks/bench_calibration_cost.py [--repeats 20]

For each of the paper's four cases (1024 x 1024 frames, ``tiwfs paper``'s simulation) two
deconvolving retrievers are built: the default (``self_calibration=True``) and one without
the fit.  The table gives each one's first frame (the model choice, and for the default the
kernel fit of the continuous models, which the pixel-centre model then beats on these
frames drawn on the pupil grid) and the median of later frames, the two timed alternately
frame by frame in this one process so that the host's load falls on both alike, their
ratio and the model kept (the maps' errors: ``tiwfs paper --no-figures --method deconvolve``).
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from tiwfs.analysis.paper.cases import CASES, simulate_case
from tiwfs.optics.retrieval.retriever import Retriever


def timed(function) -> float:
    start = time.perf_counter()
    function()
    return 1e3 * (time.perf_counter() - start)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=20, help="later frames timed per case")
    args = parser.parse_args()
    print("| case | first frame ms, fit / no fit | later frames ms, fit / no fit | ratio | model |")
    print("|---|---|---|---|---|")
    for case in CASES:
        truth, _, frame = simulate_case(case)
        fitted, bare = (
            Retriever.for_frame(
                frame, "deconvolve", support=truth.aperture, unwrap="none", self_calibration=on
            )
            for on in (True, False)
        )
        pair = (fitted, bare)
        first = [timed(lambda r=r, f=frame: r.retrieve(f)) for r in pair]
        later = [
            [timed(lambda r=r, f=frame: r.retrieve(f)) for r in pair] for _ in range(args.repeats)
        ]
        median = np.median(np.array(later), axis=0)
        print(
            f"| {case.number} | {first[0]:.0f} / {first[1]:.0f} | {median[0]:.1f} / "
            f"{median[1]:.1f} | {median[0] / median[1]:.2f} | {fitted.solver.model.sampling} |",
            flush=True,
        )


if __name__ == "__main__":
    main()
