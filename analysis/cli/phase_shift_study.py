"""``tiwfs phase-shift-study``: phase shifting against step and intensity errors."""

from __future__ import annotations

import argparse

from tiwfs.analysis.cli.options import output_folder


def register(commands) -> None:
    """Add the command's parser to ``commands`` (an argparse sub-parsers action)."""
    study = commands.add_parser(
        "phase-shift-study", help="tolerance of phase shifting to step and intensity errors"
    )
    study.add_argument(
        "--out", type=output_folder, default="tiwfs-out", help="folder for the PNG and JSON"
    )
    study.set_defaults(run=run)


def run(args: argparse.Namespace) -> int:
    """Run the study (it writes its JSON table and figure) and print the table."""
    from tiwfs.analysis.paper.phase_shift_study import format_step_error_study, step_error_study

    table = step_error_study(args.out)
    print(format_step_error_study(table))
    print(f"wrote {table['figure']}")
    return 0
