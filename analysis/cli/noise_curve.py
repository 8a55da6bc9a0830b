"""``tiwfs noise-curve``: retrieval error against photon count."""

from __future__ import annotations

import argparse

from tiwfs.analysis.cli.options import add_check, count, number, ordered, output_folder


def register(commands) -> None:
    """Add the command's parser to ``commands`` (an argparse sub-parsers action)."""
    noise = commands.add_parser(
        "noise-curve", help="retrieval error against photon count (plain and deconvolved)"
    )
    noise.add_argument(
        "--out", type=output_folder, default="tiwfs-out", help="folder for the PNG and JSON"
    )
    noise.add_argument(
        "--case", type=int, default=1, choices=(1, 2, 3, 4), help="Table 1 case of the WFE"
    )
    # log10 of a count: below 1 photon there is no frame; above 1e15 float32 pixels overflow.
    exponent = number(0.0, 15.0)
    noise.add_argument("--min-photons", type=exponent, default=5.0, help="log10 of the lowest")
    noise.add_argument("--max-photons", type=exponent, default=11.0, help="log10 of the highest")
    noise.add_argument(
        "--points", type=count(1, 1000), default=13, help="photon counts, log-spaced"
    )
    noise.add_argument("--seeds", type=count(1, 1000), default=3, help="noise draws per point")
    noise.add_argument("--read-noise", type=number(0.0), default=0.0, help="e- RMS per pixel")
    add_check(noise, ordered("--min-photons", "--max-photons"))
    noise.set_defaults(run=run)


def run(args: argparse.Namespace) -> int:
    """Measure the curve, write its JSON table and figure, print the table."""
    import numpy as np

    from tiwfs.analysis.paper.noise_curve import format_noise_curve, noise_curve, write_noise_curve

    photons = np.logspace(args.min_photons, args.max_photons, args.points)
    table = noise_curve(args.case, photons, seeds=args.seeds, read_noise=args.read_noise)
    table_path, figure_path = write_noise_curve(table, args.out)
    print(format_noise_curve(table))
    print(f"wrote {table_path} and {figure_path}")
    return 0
