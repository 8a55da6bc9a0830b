"""The header cards of a FITS frame: what they are called, what they hold, how they are checked.

Every value is SI (metres, radians) except ``BASEANGL``, which FITS users expect in degrees.
``CRPIX1``/``CRPIX2`` follow the FITS convention: 1-based ``(x, y)`` pixel positions, possibly
fractional.  The main pupil's support (:class:`~tiwfs.optics.pupil.support.PupilSupport`) is written
as OBSCUR, NSPIDER, SPIDERW, SEGRINGS and SEGGAP, each only when it is not zero.
:mod:`tiwfs.optics.io.fits_io` reads and writes the files with these cards.
"""

from __future__ import annotations

import math
import re
from collections.abc import Mapping
from os import PathLike

import numpy as np
from astropy.io import fits
from astropy.io.fits.verify import VerifyError

from tiwfs.optics.io.frame import Frame
from tiwfs.optics.io.toml_input import WAVELENGTHS
from tiwfs.optics.pupil.sampling import Geometry
from tiwfs.optics.pupil.support import MAX_SEGMENT_RINGS, MAX_SPIDERS, PupilSupport

PathType = str | PathLike

# Keyword -> header comment; the comment carries the unit so the file documents itself.
_FRAME_COMMENTS = {
    "WAVELEN": "[m] centre wavelength",
    "FOCALLEN": "[m] effective focal length",
    "PIXSCALE": "[m] detector pixel pitch",
    "PUPDIAM": "[m] main pupil diameter",
    "REFDIAM": "[m] reference pupil diameter",
    "BASELINE": "[m] main-to-reference pupil centre distance",
    "BASEANGL": "[deg] baseline direction from +x towards +y",
    "CRPIX1": "[pixel] 1-based x of the optical axis",
    "CRPIX2": "[pixel] 1-based y of the optical axis",
    "BANDWID": "[m] full spectral bandwidth",
}
_REQUIRED = ("WAVELEN", "FOCALLEN", "PIXSCALE", "PUPDIAM", "REFDIAM", "BASELINE")
#: PupilSupport field -> (FITS keyword, comment).
SUPPORT_CARDS = {
    "obscuration": ("OBSCUR", "central obscuration radius / R"),
    "spiders": ("NSPIDER", "number of spider vanes"),
    "spider_width": ("SPIDERW", "[m] full spider vane width"),
    "segment_rings": ("SEGRINGS", "hexagon rings around the central segment"),
    "segment_gap": ("SEGGAP", "[m] gap between segments"),
}
_SUPPORT_KEYWORDS = {key for key, _ in SUPPORT_CARDS.values()}
#: The whole-number support cards and their caps (those of a design file).
_WHOLE_NUMBERS = {"spiders": MAX_SPIDERS, "segment_rings": MAX_SEGMENT_RINGS}
# Cards that describe the file itself rather than the frame, so never round-trip as extras.
_STRUCTURAL = re.compile(
    r"(SIMPLE|BITPIX|NAXIS\d*|EXTEND|BSCALE|BZERO|CHECKSUM|DATASUM|NSTEPS|PHSTEP\d+)$"
)
_LEGAL_KEYWORD = re.compile(r"[A-Z0-9_-]{1,8}$")
#: The largest phase step a cube's PHSTEPk may record, radians: a thousand waves of delay.
#: Beyond it a value is a slip (1e30 rad has no meaningful cosine: its float spacing alone is
#: 1e14 rad), not a delay line's step.
MAX_PHASE_STEP = 2000 * math.pi


class FitsKeywordError(KeyError, ValueError):
    """A required FITS keyword is missing; catchable as ``KeyError`` or ``ValueError``."""

    def __init__(self, keyword: str, path: PathType) -> None:
        super().__init__(keyword, str(path))
        self.keyword = keyword
        self.path = str(path)

    def __str__(self) -> str:
        # KeyError would otherwise print the repr of its first argument only.
        return f"required FITS keyword {self.keyword} is missing from {self.path}"


def _frame_cards(frame: Frame) -> list[tuple[str, float, str]]:
    """``(keyword, value, comment)`` cards describing a frame's geometry and support."""
    geometry = frame.geometry
    values = {
        "WAVELEN": frame.wavelength,
        "FOCALLEN": frame.focal_length,
        "PIXSCALE": frame.pixel_pitch,
        "PUPDIAM": 2 * geometry.pupil_radius,
        "REFDIAM": 2 * geometry.reference_radius,
        "BASELINE": geometry.baseline,
        "BASEANGL": math.degrees(geometry.baseline_angle),
        "CRPIX1": frame.crpix[0],
        "CRPIX2": frame.crpix[1],
    }
    if frame.bandwidth > 0:
        values["BANDWID"] = frame.bandwidth
    cards = [(key, float(value), _FRAME_COMMENTS[key]) for key, value in values.items()]
    for name, value in frame.support.nonzero().items():
        key, comment = SUPPORT_CARDS[name]
        cards.append((key, int(value) if name in _WHOLE_NUMBERS else float(value), comment))
    return cards


def frame_header(frame: Frame) -> fits.Header:
    """Header with the geometry and support cards followed by the frame's extra cards.

    Raises
    ------
    ValueError
        If an ``extra`` keyword is not a legal FITS keyword or is one that the geometry, the
        support or the file structure sets.
    """
    header = fits.Header()
    for key, value, comment in _frame_cards(frame):
        header[key] = (value, comment)
    for key, value in frame.extra.items():
        if not isinstance(key, str) or not _LEGAL_KEYWORD.match(key):
            raise ValueError(
                f"frame.extra keyword {key!r} is not a FITS keyword (1 to 8 characters "
                "from A-Z, 0-9, '_' and '-')"
            )
        if key in _FRAME_COMMENTS or key in _SUPPORT_KEYWORDS or _STRUCTURAL.match(key):
            raise ValueError(
                f"frame.extra keyword {key} is reserved: write_frame sets it itself (from the "
                "geometry, frame.support or the file structure)"
            )
        header[key] = value
    return header


def check_cards(header: fits.Header, path: PathType) -> None:
    """Raise ``ValueError`` naming the first card whose value astropy cannot parse.

    astropy parses a card only when it is read and then raises its own ``VerifyError``
    (``WAVELEN = NAN``, ``6.328E-07.5``); reading every card here names the card and the file.
    """
    for card in header.cards:
        try:
            card.value  # noqa: B018 -- the access is the parse
        except (VerifyError, ValueError):
            # Not card.image: printing the card makes astropy "fix" it, with warnings.
            raise ValueError(
                f"FITS card {card.keyword} in {path} cannot be parsed: its value is not a FITS "
                "number, string or logical (write 6.328E-07, not NAN or 6.328E-07.5)"
            ) from None


def number(header: Mapping, key: str, path: PathType) -> float:
    """``header[key]`` as a float, raising ``ValueError`` naming the keyword if it is not one."""
    value = header[key]
    if isinstance(value, bool) or not isinstance(value, (int, float, np.number)):
        raise ValueError(f"FITS keyword {key} = {value!r} in {path} is not a number")
    return float(value)


def _resolve(header: fits.Header, overrides: Mapping[str, float] | None, path: PathType) -> dict:
    """Geometry keyword values from the header with the overrides on top."""
    resolved = {key: header[key] for key in _FRAME_COMMENTS if key in header}
    for key, value in (overrides or {}).items():
        name = key.upper()
        if name not in _FRAME_COMMENTS:
            raise ValueError(
                f"override keyword {key!r} is not a frame geometry keyword; expected one of "
                f"{', '.join(_FRAME_COMMENTS)}"
            )
        resolved[name] = value
    for key in _REQUIRED:
        if key not in resolved:
            raise FitsKeywordError(key, path)
    return {key: number(resolved, key, path) for key in resolved}


def _check_values(
    values: Mapping[str, float], n: int, path: PathType, wavelengths: tuple[float, float] | None
) -> None:
    """Raise ``ValueError`` naming the first keyword whose value is out of range (WAVELEN
    outside ``wavelengths``, default :data:`WAVELENGTHS`)."""
    for key in _REQUIRED:
        if not (math.isfinite(values[key]) and values[key] > 0):
            raise ValueError(
                f"FITS keyword {key} = {values[key]!r} in {path} must be a finite positive number"
            )
    low, high = wavelengths or WAVELENGTHS
    if not low <= values["WAVELEN"] <= high:
        # FITS lengths are metres (docs/conventions.md section 7): 632.8 is nanometres meant.
        raise ValueError(
            f"FITS keyword WAVELEN = {values['WAVELEN']!r} m in {path} lies outside "
            f"{low:g} m to {high:g} m (the card is in metres: 632.8 nm is 6.328E-07; "
            "tiwfs --wavelength-limits LOW HIGH allows others)"
        )
    if values["REFDIAM"] >= values["PUPDIAM"]:
        raise ValueError(
            f"FITS keyword REFDIAM = {values['REFDIAM']:g} m in {path} must be smaller than "
            f"PUPDIAM = {values['PUPDIAM']:g} m"
        )
    bandwidth = values.get("BANDWID", 0.0)
    if not (math.isfinite(bandwidth) and bandwidth >= 0):
        raise ValueError(f"FITS keyword BANDWID = {bandwidth!r} in {path} must be finite and >= 0")
    if bandwidth > values["WAVELEN"]:
        # A band wider than its centre wavelength is no longer quasi-monochromatic light
        # (tiwfs simulate refuses --bandwidth beyond --wavelength for the same reason).
        raise ValueError(
            f"FITS keyword BANDWID = {bandwidth:g} m in {path} must not exceed "
            f"WAVELEN = {values['WAVELEN']:g} m (allowed 0 to {values['WAVELEN']:g} m)"
        )
    if not math.isfinite(values.get("BASEANGL", 0.0)):
        raise ValueError(f"FITS keyword BASEANGL = {values['BASEANGL']!r} in {path} is not finite")
    for key in ("CRPIX1", "CRPIX2"):
        # Pixel k covers [k - 0.5, k + 0.5] in 1-based FITS coordinates.
        if key in values and not 0.5 <= values[key] <= n + 0.5:
            raise ValueError(
                f"FITS keyword {key} = {values[key]!r} in {path} lies outside the "
                f"{n}-pixel array (allowed 0.5 to {n + 0.5})"
            )


def _support(header: fits.Header, path: PathType) -> PupilSupport:
    """The support recorded by the OBSCUR ... SEGGAP cards (a clear disk where there are none)."""
    values = {}
    for name, (key, _) in SUPPORT_CARDS.items():
        if key not in header:
            continue
        value = number(header, key, path)
        if name in _WHOLE_NUMBERS:
            if not (value.is_integer() and 0 <= value <= _WHOLE_NUMBERS[name]):
                raise ValueError(
                    f"FITS keyword {key} = {header[key]!r} in {path} must be a whole number "
                    f"from 0 to {_WHOLE_NUMBERS[name]}"
                )
            value = int(value)
        values[name] = value
    try:
        return PupilSupport(**values)
    except ValueError as error:
        cards = ", ".join(f"{SUPPORT_CARDS[name][0]} = {value!r}" for name, value in values.items())
        raise ValueError(f"FITS support cards {cards} in {path}: {error}") from None


def frame_keywords(
    header: fits.Header,
    n: int,
    overrides: Mapping[str, float] | None,
    path: PathType,
    wavelengths: tuple[float, float] | None = None,
) -> dict:
    """Keyword arguments of :class:`Frame` (all but ``data``) from a header; ``wavelengths``:
    the allowed WAVELEN range (default :data:`~tiwfs.optics.io.toml_input.WAVELENGTHS`).

    Cards other than the geometry, support and structural ones come back in ``extra``.
    """
    values = _resolve(header, overrides, path)
    _check_values(values, n, path, wavelengths)
    geometry = Geometry(
        pupil_radius=values["PUPDIAM"] / 2,
        reference_radius=values["REFDIAM"] / 2,
        baseline=values["BASELINE"],
        baseline_angle=math.radians(values.get("BASEANGL", 0.0)),
    )
    if "NSATUR" in header:
        # tiwfs retrieve reports the count: it must be one.
        count = number(header, "NSATUR", path)
        if not (count.is_integer() and count >= 0):
            raise ValueError(
                f"FITS keyword NSATUR = {header['NSATUR']!r} in {path} must be a whole number "
                ">= 0 (the count of saturated pixels)"
            )
    centre = n / 2 + 1
    extra = {
        key: header[key]
        for key in header
        if key
        and key not in _FRAME_COMMENTS
        and key not in _SUPPORT_KEYWORDS
        and key not in ("COMMENT", "HISTORY")
        and not _STRUCTURAL.match(key)
    }
    return {
        "wavelength": values["WAVELEN"],
        "focal_length": values["FOCALLEN"],
        "pixel_pitch": values["PIXSCALE"],
        "geometry": geometry,
        "crpix": (values.get("CRPIX1", centre), values.get("CRPIX2", centre)),
        "bandwidth": values.get("BANDWID", 0.0),
        "extra": extra,
        "support": _support(header, path),
    }
