"""The plain retrieval's frame time against its floor, one float32 ``rfft2``, timed in one run.

Run from the repository root::

    .venv/bin/python benchmarks/bench_plain_retrieval.py [rounds]

Table 1 case 1's noiseless 1024 x 1024 frame: the plain retrieval without unwrapping
(``Retriever(..., unwrap="none").retrieve``, built once: what a closed loop calls per frame)
and one ``scipy.fft.rfft2`` of the float32 frame (the transform every retrieval must start
with), both on every core, called in turn round after round so that a shared machine's load
falls on both alike (:func:`tiwfs.analysis.bench.timing.interleaved_seconds`).  Prints the
medians and the median of the per-round ratios (issue 25's goal: at most 1.1); never asserted.
"""

from __future__ import annotations

import argparse
import os
import platform
import sys

from tiwfs.analysis.bench.arguments import rounds_argument, script_parser


def parse_arguments(argv: list[str] | None = None) -> argparse.Namespace:
    """The command line; parsed before numpy and the engine are imported."""
    parser = script_parser(__doc__)
    rounds_argument(parser, 60)
    return parser.parse_args(argv)


def main(rounds: int = 60) -> int:
    import numpy as np
    import scipy
    import scipy.fft as sfft

    from tiwfs.analysis.bench.timing import interleaved_seconds
    from tiwfs.analysis.paper.cases import CASES, build_input
    from tiwfs.optics.propagation.forward import ForwardModel
    from tiwfs.optics.propagation.two_arm import two_arm_pupil
    from tiwfs.optics.retrieval.retriever import Retriever

    case = CASES[0]
    sampling = case.sampling
    pupil = two_arm_pupil(
        sampling.n, case.pupil_pixel, case.geometry, main_opd=build_input(case).wfe
    )
    (frame,) = ForwardModel(sampling).images(pupil)
    retriever = Retriever(case.geometry, sampling, unwrap="none")
    data = np.asarray(frame, dtype=np.float32)
    times = interleaved_seconds(
        {
            "rfft2": lambda: sfft.rfft2(data, workers=-1),
            "plain": lambda: retriever.retrieve(frame),
        },
        rounds,
    )
    ratio = float(np.median(times["plain"] / times["rfft2"]))
    print(
        f"plain retrieval, Table 1 case 1 (1024^2 frame, no unwrapping), {rounds} interleaved "
        f"rounds; {os.cpu_count()} cores ({platform.processor() or platform.machine()}), "
        f"numpy {np.__version__}, scipy {scipy.__version__}; load average "
        + " ".join(f"{v:.1f}" for v in os.getloadavg())
    )
    print(
        f"  plain retrieval {np.median(times['plain']) * 1e3:.2f} ms, one float32 rfft2 "
        f"{np.median(times['rfft2']) * 1e3:.2f} ms (all workers): {ratio:.2f} of it"
    )
    return 0


if __name__ == "__main__":
    sys.exit(main(parse_arguments().rounds))
