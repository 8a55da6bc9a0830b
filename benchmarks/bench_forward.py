"""The forward model's frame time against its floor and a peer, timed in one run.

Run from the repository root::

    .venv/bin/python benchmarks/bench_forward.py [rounds]

Table 1 case 1 (1024 x 1024 frame, 129-pixel pupil, reference at 1 m): the noiseless frame of
the aberrated two-arm pupil by one complex64 ``scipy.fft.fft2`` of 1024 x 1024 (the floor), by
tiwfs (``ForwardModel.intensity``, propagator built) and by HCIPy (optional, skipped when
absent) at its best set-up: the matrix Fourier transform from a pupil grid cropped to both
arms.  :func:`tiwfs.analysis.bench.forward.forward_bench` (which ``tiwfs bench`` reports too)
calls them in turn, round after round, so that the load of a shared machine falls on all alike:
the floor and tiwfs in wall time with all workers, then in the calling thread's CPU time with
one worker each, then tiwfs and HCIPy in rounds of their own (HCIPy's matrix products slow
whatever runs next).  Medians, and medians of the per-round ratios; HCIPy's frame is compared
with ours (peak-normalised), so that the timing is of the same image.  Printed, never asserted.
"""

from __future__ import annotations

import argparse
import os
import platform
import sys

from tiwfs.analysis.bench.arguments import rounds_argument, script_parser


def parse_arguments(argv: list[str] | None = None) -> argparse.Namespace:
    """The command line; parsed before numpy and the forward model are imported."""
    parser = script_parser(__doc__)
    rounds_argument(parser, 40)
    return parser.parse_args(argv)


def main(rounds: int = 40) -> int:
    import numpy as np
    import scipy

    from tiwfs.analysis.bench.forward import format_forward, forward_bench

    print(
        f"forward model, Table 1 case 1 (1024^2 frame), {rounds} interleaved rounds; "
        f"{os.cpu_count()} cores ({platform.processor() or platform.machine()}), numpy "
        f"{np.__version__}, scipy {scipy.__version__}; load average "
        + " ".join(f"{v:.1f}" for v in os.getloadavg())
    )
    print("\n".join(format_forward(forward_bench(rounds))))
    return 0


if __name__ == "__main__":
    sys.exit(main(parse_arguments().rounds))
