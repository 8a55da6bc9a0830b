"""The ray engine's trace of 1e6 rays through the Hubble example, against its numpy engine
and Optiland, timed in one run.

Run from the repository root::

    .venv/bin/python benchmarks/bench_raytrace.py [rounds]

The same seeded 1e6 entrance-pupil points through ``optics/raytrace/examples/hubble.toml``
(M1, M2, image; the central obscuration vignettes a sixth of them), by

* tiwfs ``launch`` with the compiled kernel (:mod:`tiwfs.optics.raytrace.kernel.compiled`, numba,
  all cores), the default where numba is installed;
* tiwfs ``launch`` with ``engine="numpy"``: the namespace code on numpy arrays (the engine
  before the kernel, and the fallback without numba);
* Optiland (optional, not a dependency; skipped when absent): ``trace_generic`` of the same
  normalised pupil points through the same prescription.

Called in turn, round after round (``tiwfs.analysis.bench.timing.interleaved_seconds``);
the table gives medians and the medians of the per-round ratios.  The two tiwfs engines'
results are compared bit for bit first.  Timings are printed, never asserted.
"""

from __future__ import annotations

import argparse
import os
import platform
import sys

from tiwfs.analysis.bench.arguments import rounds_argument, script_parser


def parse_arguments(argv: list[str] | None = None) -> argparse.Namespace:
    """The command line; parsed before numpy and the ray engine are imported."""
    parser = script_parser(__doc__)
    rounds_argument(parser, 10)
    return parser.parse_args(argv)


def main(rounds: int = 10) -> int:
    import numpy as np

    from tiwfs.analysis.bench.raytrace import HUBBLE, optiland_tracer, pupil_points
    from tiwfs.analysis.bench.timing import interleaved_seconds, ratio_table
    from tiwfs.optics.raytrace.files.prescription import load_prescription
    from tiwfs.optics.raytrace.launch import launch

    system = load_prescription(HUBBLE)
    x, y = pupil_points(system, 1_000_000)
    compiled, plain = (launch(system, x, y, engine=e) for e in ("auto", "numpy"))
    same = all(
        np.array_equal(a, b)
        for a, b in zip(
            (*compiled.position, *compiled.direction, compiled.opl, compiled.failure),
            (*plain.position, *plain.direction, plain.opl, plain.failure),
            strict=True,
        )
    )
    functions = {
        f"tiwfs launch, engine {compiled.engine}": lambda: launch(system, x, y),
        "tiwfs launch, engine numpy": lambda: launch(system, x, y, engine="numpy"),
    }
    optiland = optiland_tracer(system, np.stack([x, y]))
    if optiland is not None:
        functions["Optiland trace_generic"] = optiland
    times = interleaved_seconds(functions, rounds)
    print(
        f"ray trace, Hubble, {x.size:.0e} rays x {len(system.surfaces)} surfaces, {rounds} "
        f"interleaved rounds; {os.cpu_count()} cores "
        f"({platform.processor() or platform.machine()}), numpy {np.__version__}"
    )
    first = list(functions)[0]
    print(ratio_table(times, {"/ tiwfs": first}))
    print(f"numba and numpy engines bit-identical on these rays: {same}")
    if optiland is None:
        print("Optiland not installed: no peer timed (pip install optiland)")
    return 0 if same else 1


if __name__ == "__main__":
    sys.exit(main(parse_arguments().rounds))
