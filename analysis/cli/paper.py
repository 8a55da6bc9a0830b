"""``tiwfs paper``: the paper's Table 1 and figures."""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from tiwfs.analysis.cli.options import METHOD_NAMES, UNWRAP_CHOICES, UNWRAP_HELP, output_folder


def register(commands) -> None:
    """Add the command's parser to ``commands`` (an argparse sub-parsers action)."""
    paper = commands.add_parser("paper", help="reproduce Table 1 and its figures")
    paper.add_argument("--out", type=output_folder, default="tiwfs-out", help="output folder")
    paper.add_argument("--json", action="store_true", help="print the table as JSON")
    paper.add_argument("--unwrap", default="auto", choices=UNWRAP_CHOICES, help=UNWRAP_HELP)
    paper.add_argument("--no-figures", action="store_true", help="skip the PNG figures")
    paper.add_argument(
        "--method",
        nargs="+",
        default=["plain"],
        choices=METHOD_NAMES,
        help="add each method's difference map to the table (the plain rows are always there): "
        "deconvolve: eq. 15 solved on the same frames; phase-shift: four frames with the "
        "reference arm stepped by 0, pi/2, pi, 3pi/2; phase-shift-deconvolve: both",
    )
    paper.set_defaults(run=run)


def run(args: argparse.Namespace) -> int:
    """Run the four cases, write table1.json and the figures, print the table."""
    from tiwfs.analysis.paper import cases as paper

    extra = [method for method in args.method if method != "plain"]
    results = [paper.run_case(case, unwrap=args.unwrap, methods=extra) for case in paper.CASES]
    out = Path(args.out)
    table, figures = paper.write_table1(results, out, figures=not args.no_figures)
    if args.json:
        print(json.dumps(table, indent=2))
    else:
        print(paper.format_caption(results))
        print(paper.format_table(results))
        drawn = f" and {len(figures)} figures to {out}/" if figures else " (no figures asked for)"
        print(f"\nWrote {out / 'table1.json'}{drawn}")
    return 0
