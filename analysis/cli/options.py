"""Option groups and argument types that several ``tiwfs`` commands share.

Only the standard library and :mod:`tiwfs.optics.retrieval.unwrap_methods` are imported here: every
command's parser is built for ``tiwfs --help``, which must not wait for numpy or scipy.
"""

from __future__ import annotations

import argparse
import math
import os
from collections.abc import Callable, Sequence

# The unwrapping choices of every command that retrieves: the library's own list.
from tiwfs.optics.retrieval.unwrap_methods import UNWRAP_METHODS as UNWRAP_CHOICES

#: The four retrieval methods (:data:`tiwfs.optics.retrieval.retriever.METHODS`), named here so that
#: the parsers are built without importing the optics.
METHOD_NAMES = ("plain", "deconvolve", "phase-shift", "phase-shift-deconvolve")

#: The deconvolution's rules for its weight
#: (:data:`tiwfs.optics.retrieval.options.REGULARIZATION_RULES`), named here for the same reason.
REGULARIZATION_RULES = ("auto", "wiener", "discrepancy")

#: The help text of every ``--unwrap`` option.
UNWRAP_HELP = (
    "phase unwrapping of the retrieved map: auto is quality-guided where the wrapped map has "
    "phase jumps, else none; least-squares: weighted least squares; none: the wrapped phase"
)

__all__ = [
    "UNWRAP_HELP",
    "METHOD_NAMES",
    "UNWRAP_CHOICES",
    "LENGTH_LIMITS",
    "WAVELENGTHS",
    "add_check",
    "agf_file",
    "bounded_length",
    "count",
    "regularization",
    "geometry_options",
    "length",
    "limits",
    "number",
    "ordered",
    "output_file",
    "output_folder",
    "parse_zernike",
    "refuse_overwriting_input",
    "support_from_options",
    "support_options",
    "term_count",
    "terms_option",
    "wavelength_limits_option",
    "zernike_term",
]

#: The wavelengths accepted unless ``--wavelength-limits`` says otherwise, metres: the value
#: of :data:`tiwfs.optics.io.toml_input.WAVELENGTHS` (not imported: it would load astropy).
WAVELENGTHS = (100e-9, 30e-6)


#: The physically plausible range (metres) of each length option, ``(low, high, low_included)``:
#: a value outside is refused with the option, the value and the limit, which catches a user
#: who gives nanometres without the unit (``--wavelength 632.8``).
LENGTH_LIMITS = {
    # Any positive length here; the range (WAVELENGTHS or --wavelength-limits) is checked
    # once every option is read, since --wavelength-limits may come after --wavelength.
    "--wavelength": (0.0, 1e9, False),
    "--at-wavelength": (0.0, 1e9, False),
    "--pixel-pitch": (0.0, 1e-3, False),
    "--focal-length": (0.0, 1e4, False),
    "--pupil-diameter": (0.0, 100.0, False),
    "--reference-diameter": (0.0, 100.0, False),
    "--baseline": (0.0, 1e3, False),
    "--spider-width": (0.0, 10.0, True),
    "--segment-gap": (0.0, 10.0, True),
    "--bandwidth": (0.0, 30e-6, True),
    "--wavelength-limits": (0.0, 1e9, False),
}


def refuse_overwriting_input(out: str | None, **inputs: str | None) -> None:
    """Raise ``ValueError`` when ``--out`` names one of the command's input files, so that a
    run never replaces the file it reads (``inputs``: option or argument name -> path)."""
    if out is None:
        return
    target = os.path.realpath(out)
    for name, path in inputs.items():
        if path is not None and os.path.realpath(path) == target:
            raise ValueError(f"--out {out} is the {name} input {path}: give another output file")


def bounded_length(option: str) -> Callable[[str], float]:
    """The argument type of a length option: metres or a number with its unit ("632.8 nm"),
    inside ``LENGTH_LIMITS[option]``, else an error naming the option, the value and the
    limit."""
    low, high, low_included = LENGTH_LIMITS[option]

    def parse(text: str) -> float:
        metres = length(text)
        inside = (metres >= low if low_included else metres > low) and metres <= high
        if not inside:
            raise argparse.ArgumentTypeError(
                f"{text!r} is {metres:.6g} m, {_outside(metres, low, high, low_included)}"
            )
        return metres

    parse.__name__ = "length"
    return parse


def _outside(metres: float, low: float, high: float, low_included: bool) -> str:
    """The end of the message for a length outside ``[low, high]`` (``(low, high]``)."""
    opening = "[" if low_included else "("
    hint = " (a bare number is metres: give the unit, e.g. '632.8 nm')" * (metres > high)
    return f"outside the plausible range {opening}{low:g} m, {high:g} m]{hint}"


def number(
    low: float = -math.inf,
    high: float = math.inf,
    low_included: bool = True,
    high_included: bool = True,
) -> Callable[[str], float]:
    """The argument type of a dimensionless option: a finite number within ``low`` and
    ``high`` (each included unless said otherwise), else an error giving the value and the
    limit (argparse adds the option's name)."""

    def parse(text: str) -> float:
        try:
            value = float(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"expected a number, got {text!r}") from None
        if not math.isfinite(value):
            raise argparse.ArgumentTypeError(f"expected a finite number, got {text!r}")
        above = value >= low if low_included else value > low
        below = value <= high if high_included else value < high
        if not (above and below):
            # An infinite end is open: the value must be finite.
            opening = "[("[not low_included or math.isinf(low)]
            closing = "])"[not high_included or math.isinf(high)]
            raise argparse.ArgumentTypeError(
                f"{text!r} is outside {opening}{low:g}, {high:g}{closing}"
            )
        return value

    parse.__name__ = "number"
    return parse


def count(low: int = 0, high: int = 2**31 - 1) -> Callable[[str], int]:
    """The argument type of a count or an index: a whole number in ``[low, high]`` (``2.5``
    and ``1e9`` are refused, not rounded or allocated), else an error giving the value and
    the limit."""

    def parse(text: str) -> int:
        try:
            value = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"expected a whole number, got {text!r}") from None
        if not low <= value <= high:
            raise argparse.ArgumentTypeError(f"{text!r} is outside [{low}, {high}]")
        return value

    parse.__name__ = "count"
    return parse


def regularization(text: str) -> str | float:
    """The argument type of ``--regularization``: a rule of :data:`REGULARIZATION_RULES` or a
    fixed weight, a finite number >= 0 (argparse adds the option's name to the error)."""
    if text in REGULARIZATION_RULES:
        return text
    try:
        value = float(text)
    except ValueError:
        value = math.nan
    if not (math.isfinite(value) and value >= 0):
        rules = ", ".join(repr(rule) for rule in REGULARIZATION_RULES)
        raise argparse.ArgumentTypeError(f"expected {rules} or a number >= 0, got {text!r}")
    return value


def apodization(text: str) -> str | float:
    """The argument type of ``--apodization``: ``auto`` or a Tukey fraction in [0, 1]."""
    return text if text == "auto" else number(0.0, 1.0)(text)


def agf_file(text: str) -> str:
    """A ``--glass-catalogue``: an existing Zemax ``.agf`` file."""
    if not text.lower().endswith(".agf"):
        raise argparse.ArgumentTypeError(f"{text!r} is not a Zemax .agf glass catalogue")
    if not os.path.isfile(text):
        raise argparse.ArgumentTypeError(f"{text!r}: no such file")
    return text


def output_file(text: str) -> str:
    """The path of a file a command writes, checked before any work: not a folder, and in a
    folder that exists and may be written."""
    if os.path.isdir(text):
        raise argparse.ArgumentTypeError(f"{text!r} is a folder: give a file name")
    folder = os.path.dirname(text) or "."
    if not os.path.isdir(folder):
        raise argparse.ArgumentTypeError(f"{text!r}: the folder {folder!r} does not exist")
    if not os.access(folder, os.W_OK):
        raise argparse.ArgumentTypeError(f"{text!r}: the folder {folder!r} is not writable")
    return text


def output_folder(text: str) -> str:
    """The path of a folder a command writes into (made if missing), checked before any
    work: no file stands on its path, and its nearest existing folder may be written."""
    existing = os.path.abspath(text)
    while not os.path.exists(existing):
        existing = os.path.dirname(existing)
    if not os.path.isdir(existing):
        raise argparse.ArgumentTypeError(f"{text!r}: {existing!r} is a file, not a folder")
    if not os.access(existing, os.W_OK):
        raise argparse.ArgumentTypeError(f"{text!r}: the folder {existing!r} is not writable")
    return text


def add_check(parser: argparse.ArgumentParser, check: Callable[[argparse.Namespace], str]) -> None:
    """Check the parsed options together once all are read (``tiwfs`` parsers run each
    check; a non-empty message is a usage error, exit 2): ranges that depend on two options."""
    parser.set_defaults(checks=(*(parser.get_default("checks") or ()), check))


def ordered(low: str, high: str) -> Callable[[argparse.Namespace], str]:
    """A check that option ``low`` (e.g. ``--min-photons``) does not exceed option ``high``."""

    def check(args: argparse.Namespace) -> str:
        values = [getattr(args, option.lstrip("-").replace("-", "_")) for option in (low, high)]
        if None not in values and not values[0] <= values[1]:
            return f"argument {low}: {values[0]:g} must not exceed {high} {values[1]:g}"
        return ""

    return check


def wavelength_limits_option(parser: argparse.ArgumentParser) -> None:
    """``--wavelength-limits LOW HIGH``: the wavelengths to accept, on the command line and
    in the files the command reads, instead of :data:`WAVELENGTHS` (100 nm to 30 um)."""
    parser.add_argument(
        "--wavelength-limits",
        type=bounded_length("--wavelength-limits"),
        nargs=2,
        metavar=("LOW", "HIGH"),
        help="accept wavelengths in [LOW, HIGH] (m, or with a unit) instead of 100 nm to 30 um, "
        "in the options and in the files read",
    )
    add_check(parser, _wavelength_in_limits)


def limits(args: argparse.Namespace) -> tuple[float, float] | None:
    """The ``--wavelength-limits`` given, as the ``wavelengths`` argument of the loaders."""
    return None if args.wavelength_limits is None else tuple(args.wavelength_limits)


def _wavelength_in_limits(args: argparse.Namespace) -> str:
    """The check of ``--wavelength`` against ``--wavelength-limits`` (or the default)."""
    low, high = args.wavelength_limits or WAVELENGTHS
    if not low < high:
        return f"argument --wavelength-limits: LOW {low:g} m must be below HIGH {high:g} m"
    for option in ("--wavelength", "--at-wavelength"):
        given = getattr(args, option[2:].replace("-", "_"), None)
        for wavelength in given if isinstance(given, list) else [given]:
            if wavelength is not None and not low <= wavelength <= high:
                return (
                    f"argument {option}: {wavelength:.6g} m is "
                    f"{_outside(wavelength, low, high, True)}; "
                    "--wavelength-limits LOW HIGH allows others"
                )
    return ""


def geometry_options(parser: argparse.ArgumentParser, required: bool) -> None:
    """The frame geometry options (lengths in metres or with a unit); ``required``: with the
    defaults ``simulate`` uses, otherwise unset (``retrieve`` then reads the frame header)."""
    options = (
        ("--wavelength", 632.8e-9, "WAVELEN", "m, or with a unit ('632.8 nm')"),
        ("--focal-length", 5.0, "FOCALLEN", "m, or with a unit"),
        ("--pupil-diameter", 0.5, "PUPDIAM", "2R: m, or with a unit"),
        ("--reference-diameter", 0.05, "REFDIAM", "2r: m, or with a unit"),
        ("--baseline", 1.0, "BASELINE", "B: m, or with a unit"),
    )
    for option, default, key, text in options:
        parser.add_argument(
            option,
            type=bounded_length(option),
            default=default if required else None,
            help=text if required else f"{text}; default: the frame's {key}",
        )
    parser.add_argument(
        "--baseline-angle",
        type=number(),
        default=0.0 if required else None,
        help="deg, from +x towards +y" + ("" if required else "; default: the frame's BASEANGL"),
    )
    parser.add_argument(
        "--crpix",
        type=number(),
        nargs=2,
        metavar=("CRPIX1", "CRPIX2"),
        default=None,
        help="1-based (x, y) detector pixel of the optical axis, fractional allowed"
        + ("; default: the array centre" if required else "; default: the frame's CRPIX1/2"),
    )
    parser.add_argument(
        "--allow-overlap", action="store_true", help="accept B <= 3R + r with a warning"
    )
    wavelength_limits_option(parser)


def support_options(parser: argparse.ArgumentParser) -> None:
    """Main pupil support; ``simulate`` records it in the header, ``retrieve`` reads it back."""
    group = parser.add_argument_group(
        "main pupil support (recorded as OBSCUR, NSPIDER, SPIDERW, SEGRINGS, SEGGAP)"
    )
    group.add_argument(
        "--obscuration",
        type=number(0.0, 1.0, high_included=False),
        help="central obscuration radius / R, in [0, 1)",
    )
    group.add_argument("--spiders", type=count(0, MAX_SPIDERS), help="number of spider vanes")
    group.add_argument(
        "--spider-width", type=bounded_length("--spider-width"), help="full vane width, m or unit"
    )
    group.add_argument(
        "--segments",
        type=count(0, MAX_SEGMENT_RINGS),
        help="hexagon rings around the centre (0: disk)",
    )
    group.add_argument(
        "--segment-gap", type=bounded_length("--segment-gap"), help="m, or with a unit ('4 mm')"
    )


#: The most spider vanes and segment rings a support may have: the values of
#: :data:`tiwfs.optics.pupil.support.MAX_SPIDERS` and ``MAX_SEGMENT_RINGS`` (tests check), written
#: out so that the parser loads no numpy.
MAX_SPIDERS, MAX_SEGMENT_RINGS = 64, 30

#: ``support_options`` destinations and the :class:`~tiwfs.optics.pupil.support.PupilSupport`
#: fields they set.
_SUPPORT_FIELDS = {
    "obscuration": "obscuration",
    "spiders": "spiders",
    "spider_width": "spider_width",
    "segments": "segment_rings",
    "segment_gap": "segment_gap",
}


def support_from_options(args: argparse.Namespace, recorded=None):
    """The ``support_options`` given on the command line on top of ``recorded``.

    ``recorded`` is a :class:`~tiwfs.optics.pupil.support.PupilSupport` (a frame's
    ``frame.support``); default a clear disk.  Options left out keep its values.
    """
    from dataclasses import replace

    from tiwfs.optics.pupil.support import PupilSupport

    given = {
        name: getattr(args, option)
        for option, name in _SUPPORT_FIELDS.items()
        if getattr(args, option) is not None
    }
    recorded = recorded or PupilSupport()
    # Vanes of no width block nothing: a slip, which the library would word in its own terms.
    spiders = given.get("spiders", recorded.spiders)
    if spiders and not given.get("spider_width", recorded.spider_width):
        raise ValueError(
            f"--spiders {spiders} needs --spider-width (the full vane width, e.g. '10 mm'; > 0)"
        )
    return replace(recorded, **given)


def terms_option(parser: argparse.ArgumentParser) -> None:
    """``--terms``: how many Noll Zernike terms a report lists (1 to N)."""
    parser.add_argument(
        "--terms", type=term_count, default=11, help="Noll Zernike terms (default 11)"
    )


def term_count(text: str) -> int:
    """A Zernike term count from the command line: an integer >= 1."""
    try:
        count = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected an integer >= 1, got {text!r}") from None
    if count < 1:
        raise argparse.ArgumentTypeError(f"must be >= 1, got {count}")
    return count


def zernike_term(text: str) -> tuple[int, float]:
    """One ``--zernike J=VALUE`` term: a Noll index >= 1 and a finite coefficient."""
    j, _, value = text.partition("=")
    try:
        index, coefficient = int(j), float(value)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected J=VALUE (e.g. 4=0.1), got {text!r}") from None
    if index < 1 or not math.isfinite(coefficient):
        raise argparse.ArgumentTypeError(
            f"{text!r}: J must be a Noll index >= 1 and VALUE a finite number"
        )
    return index, coefficient


def parse_zernike(
    terms: Sequence[tuple[int, float]], unit: str, wavelength: float
) -> dict[int, float]:
    """``--zernike J=VALUE ...`` terms (:func:`zernike_term`) as Noll index to coefficient in
    metres."""
    scale = {"m": 1.0, "nm": 1e-9, "waves": wavelength}[unit]
    return {j: value * scale for j, value in terms}


def length(text: str) -> float:
    """A finite length from the command line: metres, or a number with its unit ("632.8 nm").

    astropy (for the units) is imported only for a value that is not a bare number.
    """
    try:
        metres = float(text)
    except ValueError:
        import astropy.units as u

        try:
            metres = float(u.Quantity(text).to_value(u.m))
        except (ValueError, TypeError, u.UnitConversionError):
            raise argparse.ArgumentTypeError(
                f"expected a length such as 632.8e-9 or '632.8 nm', got {text!r}"
            ) from None
    if not math.isfinite(metres):
        raise argparse.ArgumentTypeError(f"must be a finite length, got {text!r}")
    return metres
