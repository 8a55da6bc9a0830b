"""``tiwfs tolerance``: a tolerance study and its HTML report."""

from __future__ import annotations

import argparse
import sys

from tiwfs.analysis.cli.file_kinds import check_kind
from tiwfs.analysis.cli.options import limits, output_folder, wavelength_limits_option
from tiwfs.analysis.cli.runner_options import add_runner_options, runner_errors, runner_options


def register(commands) -> None:
    """Add the command's parser to ``commands`` (an argparse sub-parsers action)."""
    tolerance = commands.add_parser(
        "tolerance", help="run a tolerance study (TOML) and write its HTML report"
    )
    tolerance.add_argument("study", help="study TOML (see analysis/examples/)")
    tolerance.add_argument(
        "--out", type=output_folder, required=True, help="folder for report.html, results.json"
    )
    add_runner_options(tolerance)
    wavelength_limits_option(tolerance)
    tolerance.set_defaults(run=run)


def run(args: argparse.Namespace) -> int:
    from tiwfs.analysis.execution.results import index_ranges
    from tiwfs.analysis.tolerancing.run import run_study
    from tiwfs.analysis.tolerancing.study import load_study

    check_kind(args.study, "tolerance study")
    study = load_study(args.study, limits(args))
    with runner_errors():
        paths, results = run_study(study, args.out, **runner_options(args))
    print(f"wrote {paths['report.html']} and {paths['results.json']}")
    if "monte_carlo" not in results:
        return 0
    stats, failed = results["monte_carlo"]["statistics"], results["monte_carlo"]["failed"]
    if stats["trials_per_second"] is not None:
        run_now = f"{stats['trials_run']} run at {stats['trials_per_second']:.3g} trials/s"
    else:
        run_now = f"{stats['trials_run']} run" if stats["trials_run"] else "none run"
    resumed = f", {stats['trials_resumed']} from the store" if stats["trials_resumed"] else ""
    mean = f", mean {stats['mean'] * 1e9:.4g} nm" if stats["trials"] else ""
    print(f"Monte Carlo: {stats['trials']} trials{mean} ({run_now}{resumed})")
    if not failed:
        return 0
    first = failed[0]
    print(
        f"tiwfs tolerance: {len(failed)} Monte Carlo trial{'s' * (len(failed) != 1)} failed "
        f"(indices {index_ranges(f['index'] for f in failed)}; trial {first['index']}: "
        f"{first['error']}); the report and results.json list each with its error and leave "
        "it out of the statistics: fix the cause and rerun with --resume",
        file=sys.stderr,
    )
    return 1
