"""Print the engine timing table (same as ``tiwfs bench``): python benchmarks/bench_engine.py."""

from __future__ import annotations

import argparse

from tiwfs.analysis.bench.arguments import script_parser


def parse_arguments(argv: list[str] | None = None) -> argparse.Namespace:
    """The command line (no arguments); parsed before the engine is imported."""
    parser = script_parser(__doc__)
    return parser.parse_args(argv)


if __name__ == "__main__":
    parse_arguments()
    from tiwfs.analysis.bench.engine import format_bench, run_bench

    print(format_bench(run_bench()))
