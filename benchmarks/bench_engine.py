"""Print the engine timing table (same as ``tiwfs bench``): python benchmarks/bench_engine.py."""

from __future__ import annotations

from tiwfs.analysis.bench.arguments import script_parser

if __name__ == "__main__":
    script_parser(__doc__).parse_args()  # no arguments; --help: the docstring
    from tiwfs.analysis.bench.engine import format_bench, run_bench

    print(format_bench(run_bench()))
