"""The command line of a ``benchmarks/`` script: its docstring as the help, and the number of
interleaved rounds that the timing scripts take.  Imports nothing heavy, so that ``--help``
answers before numpy and the engine load."""

from __future__ import annotations

import argparse

from tiwfs.analysis.cli.options import count


def script_parser(description: str | None) -> argparse.ArgumentParser:
    """A parser whose help is the script's docstring ``description``, laid out as written."""
    return argparse.ArgumentParser(
        description=description, formatter_class=argparse.RawDescriptionHelpFormatter
    )


def rounds_argument(parser: argparse.ArgumentParser, default: int) -> None:
    """The optional positional ``rounds``: a whole number of at least 1, default ``default``."""
    parser.add_argument(
        "rounds",
        nargs="?",
        type=count(1),
        default=default,
        help=f"interleaved rounds (default {default})",
    )
