"""The ``tiwfs`` command line: one module per subcommand, each a parser and a call into the library.

Commands: ``paper``, ``simulate``, ``retrieve``, ``noise-curve``, ``phase-shift-study``,
``tolerance``, ``trade``, ``optimize``, ``layout``, ``trace``, ``bench``, ``examples``,
``compare``.  Each module ``tiwfs.analysis.cli.NAME`` has ``register(commands)``, which adds
its parser, and ``run(args)``; shared option groups and argument types are in
:mod:`tiwfs.analysis.cli.options`.  Computation and text formatting live in the library next to
what they describe; the library modules are imported inside ``run``, so that ``tiwfs --help``
stays fast and loads none of pyvista, vtk, dask or casadi (tests/test_dependencies.py checks;
benchmarks/bench_cli_startup.py times it).

Lengths are in metres or carry their unit ("632.8 nm"); ``--baseline-angle`` is in degrees,
``--phase-steps`` in radians, Zernike terms in ``--zernike-unit`` (waves by default) and the
detector in electrons.
"""

from __future__ import annotations

import argparse
import importlib
import re
import sys
import warnings
from collections.abc import Sequence

__all__ = ["COMMANDS", "build_parser", "main"]

#: The subcommand modules, in the order ``tiwfs --help`` lists them.
COMMANDS = (
    "paper",
    "simulate",
    "retrieve",
    "noise_curve",
    "phase_shift_study",
    "tolerance",
    "trade",
    "optimize",
    "layout",
    "trace",
    "bench",
    "examples",
    "compare",
)


class _VersionAction(argparse.Action):
    """``--version``: the installed distribution's version, read only when asked for."""

    def __init__(self, option_strings: Sequence[str], dest: str, **kwargs) -> None:
        kwargs.update(nargs=0, default=argparse.SUPPRESS)
        super().__init__(option_strings, dest, **kwargs)

    def __call__(self, parser: argparse.ArgumentParser, *_) -> None:
        from tiwfs.analysis import __version__

        print(f"{parser.prog} {__version__}")
        parser.exit()


class _HelpFormatter(argparse.HelpFormatter):
    """``--help`` with each option's default, except the unset ones (None, False, [])."""

    def _get_help_string(self, action: argparse.Action) -> str:
        text = action.help or ""
        default = action.default
        # Identity, not equality: a default of 0 or 0.0 is shown (0.0 == False).
        unset = default is None or default is False or default is argparse.SUPPRESS
        if action.option_strings and "default" not in text and not (unset or default == []):
            text += " (default: %(default)s)"
        return text


class _Parser(argparse.ArgumentParser):
    """The parser of ``tiwfs`` and each subcommand.

    Two changes to argparse's behaviour: a negative number in scientific notation
    (``--wavelength -6.3e-7``) is taken as a value, not as an unknown option, so that it reaches
    the option's own validation (argparse's pattern knows only ``-6`` and ``-0.63``); and a
    usage error prints the one-line message and where to find the options, not the whole usage.
    """

    def __init__(self, *args, **kwargs) -> None:
        kwargs.setdefault("formatter_class", _HelpFormatter)
        super().__init__(*args, **kwargs)
        self._negative_number_matcher = re.compile(r"^-(\d+\.?\d*|\.\d+)([eE][-+]?\d+)?$")

    def error(self, message: str):
        """Print ``PROG: error: MESSAGE`` and the ``--help`` hint; exit with status 2."""
        self.exit(2, f"{self.prog}: error: {message}\n(see '{self.prog} --help')\n")

    def parse_known_args(self, args=None, namespace=None):
        """Parse, then run the command's checks of options read together
        (:func:`~tiwfs.analysis.cli.options.add_check`): a failed one is a usage error."""
        namespace, extras = super().parse_known_args(args, namespace)
        for check in getattr(namespace, "checks", ()):
            problem = check(namespace)
            if problem:
                self.error(problem)
        return namespace, extras


def build_parser() -> argparse.ArgumentParser:
    """The argument parser of ``tiwfs``, every subcommand registered."""
    parser = _Parser(
        prog="tiwfs", description="Telescope-interferometer wavefront sensing (Henault 2005)."
    )
    parser.add_argument(
        "--version", action=_VersionAction, help="print the installed version and exit"
    )
    commands = parser.add_subparsers(dest="command", required=True)
    for name in COMMANDS:
        importlib.import_module(f"{__name__}.{name}").register(commands)
    return parser


def _command_warning(command: str):
    """A ``warnings.showwarning`` that prints ``tiwfs COMMAND: warning: MESSAGE``."""

    def show(message, category, filename, lineno, file=None, line=None) -> None:
        # One line, whatever the library wrote (astropy's header warnings span three).
        text = " ".join(str(message).split())
        print(f"tiwfs {command}: warning: {text}", file=file or sys.stderr)

    return show


def _os_error(error: OSError, parser: argparse.ArgumentParser, args: argparse.Namespace) -> str:
    """An operating-system error in the user's terms: the option (or argument) whose path it
    concerns, the path and the reason (``--out results: is a directory``), not
    ``[Errno 21] Is a directory: '.tmp123' -> 'results'``."""
    # The system's reason, as in "--out x: is a directory"; tiwfs' own message as it is.
    reason = error.strerror[:1].lower() + error.strerror[1:] if error.strerror else str(error)
    paths = [str(name) for name in (error.filename, error.filename2) if name is not None]
    commands = next(a for a in parser._actions if isinstance(a, argparse._SubParsersAction))
    for action in commands.choices[args.command]._actions:
        given = getattr(args, action.dest, None)
        for value in given if isinstance(given, list) else [given]:
            # The path itself, or one inside it (a folder option's files).
            if isinstance(value, str) and any(
                path == value or path.startswith(value.rstrip("/") + "/") for path in paths
            ):
                name = action.option_strings[0] if action.option_strings else action.dest
                inside = "" if value in paths else f" ({paths[-1]})"
                return f"{name} {value}: {reason}{inside}"
    return f"{paths[-1]}: {reason}" if paths else reason


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``tiwfs`` console script (and of ``python -m tiwfs``).

    Parameters
    ----------
    argv : sequence of str, optional
        The arguments after the program name; default ``sys.argv[1:]``.

    Returns
    -------
    int
        The exit status: 0 on success, 1 when a command wrote its results but did not fully
        succeed (a failed tolerance trial, an IPOPT failure), 2 on bad input (the message on
        stderr), 130 when interrupted.
    """
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        with warnings.catch_warnings():
            # A warning the library raises for the user (an accepted overlap, saturated
            # pixels) reads as one line naming the command, not as a Python source location.
            warnings.showwarning = _command_warning(args.command)
            return args.run(args)
    except OSError as error:
        print(f"tiwfs {args.command}: error: {_os_error(error, parser, args)}", file=sys.stderr)
        return 2
    except ValueError as error:
        print(f"tiwfs {args.command}: error: {error}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print(
            f"tiwfs {args.command}: interrupted; finished trials are kept: rerun with --resume",
            file=sys.stderr,
        )
        return 130
