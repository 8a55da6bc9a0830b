"""``tiwfs bench``: timings of the engine on this machine."""

from __future__ import annotations

import argparse
import json

from tiwfs.analysis.cli.options import count


def register(commands) -> None:
    """Add the command's parser to ``commands`` (an argparse sub-parsers action)."""
    bench = commands.add_parser(
        "bench", help="time the forward model, retrieval, unwrapping, ray trace, Monte Carlo"
    )
    bench.add_argument("--json", action="store_true", help="print the timings as JSON")
    bench.add_argument(
        "--repeats", type=count(1, 100_000), default=50, help="timed runs of each step"
    )
    bench.set_defaults(run=run)


def run(args: argparse.Namespace) -> int:
    """Time the engine and print the table (or JSON)."""
    from tiwfs.analysis.bench.engine import format_bench, run_bench

    report = run_bench(repeats=args.repeats)
    print(json.dumps(report, indent=2) if args.json else format_bench(report))
    return 0
