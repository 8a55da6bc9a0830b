"""What the self-calibration or the interior's inversion costs on Table 1's frames (a script).

Run from the repository root::

    python benchmarks/bench_calibration_cost.py [--repeats 20] [--option interior]

For each of the paper's four cases (1024 x 1024 frames, ``tiwfs paper``'s simulation) two
deconvolving retrievers are built: the default and one with ``--option`` off
(``self_calibration``, the default option, or ``interior``: the smooth-phase inversion of
the map's interior, docs/methods.md §2.9).  The table gives each one's first frame (the
model choice, the kernel fit of the continuous models, which the pixel-centre model then
beats on these frames drawn on the pupil grid, and the interior's inversion built) and the
median of later frames, the two timed alternately frame by frame in this one process so
that the host's load falls on both alike, their ratio, the model kept and what made the
default's interior (the maps' errors: ``tiwfs paper --no-figures --method deconvolve``).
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
    parser.add_argument(
        "--option",
        choices=("self_calibration", "interior"),
        default="self_calibration",
        help="the option timed on and off (default: self_calibration)",
    )
    args = parser.parse_args()
    name = args.option
    print(
        f"| case | first frame ms, {name} on / off | later frames ms, on / off | ratio | model "
        "| interior |"
    )
    print("|---|---|---|---|---|---|")
    for case in CASES:
        truth, _, frame = simulate_case(case)
        fitted, bare = (
            Retriever.for_frame(
                frame, "deconvolve", support=truth.aperture, unwrap="none", **{name: on}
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
            f"{median[1]:.1f} | {median[0] / median[1]:.2f} | {fitted.solver.model.sampling} | "
            f"{fitted.solver.last_interior.name if fitted.solver.last_interior else '-'} |",
            flush=True,
        )


if __name__ == "__main__":
    main()
