"""``tiwfs trade``: layout designs compared side by side."""

from __future__ import annotations

import argparse

from tiwfs.analysis.cli.file_kinds import check_kind
from tiwfs.analysis.cli.options import (
    count,
    limits,
    number,
    output_folder,
    wavelength_limits_option,
)
from tiwfs.analysis.cli.runner_options import add_runner_options, runner_errors, runner_options


def register(commands) -> None:
    """Add the command's parser to ``commands`` (an argparse sub-parsers action)."""
    trade = commands.add_parser(
        "trade",
        help="compare layout designs side by side (report)",
        description="Compare layout designs with one criterion: each design's nominal error, "
        "sensitivity ranking, C_A, delay-line stroke and bandwidth limit, in an HTML report; "
        "the rankings are printed here. The frames are noiseless, so a trade draws nothing at "
        "random and needs no seed. Each design is one trial of the study runner (--workers, "
        "--scheduler, --resume as for tiwfs tolerance).",
    )
    trade.add_argument("designs", nargs="+", help="layout design TOML files")
    trade.add_argument(
        "--out", type=output_folder, required=True, help="folder for report.html, results.json"
    )
    # The bounds of a study's [settings] n and pupil_samples (analysis/tolerancing/study.py).
    trade.add_argument("--n", type=count(16, 8192), default=512, help="frame size")
    trade.add_argument(
        "--pupil-samples", type=number(4.0, 4096.0), default=64, help="pupil pixels across 2R"
    )
    add_runner_options(trade)
    wavelength_limits_option(trade)
    trade.set_defaults(run=run)


def run(args: argparse.Namespace) -> int:
    """Compare the designs and write the trade report."""
    from tiwfs.analysis.tolerancing.criterion import Settings
    from tiwfs.analysis.tolerancing.trades import format_trade, run_trade

    for design in args.designs:
        check_kind(design, "layout design")
    settings = Settings(n=args.n, pupil_samples=args.pupil_samples)
    with runner_errors():
        paths, rows = run_trade(args.designs, args.out, settings, limits(args),
                                **runner_options(args))  # fmt: skip
    print(format_trade(rows, args.designs))
    print(f"wrote {paths['report.html']} and {paths['results.json']}")
    return 0
