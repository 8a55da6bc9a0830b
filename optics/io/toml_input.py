"""Reading TOML input files with units written out, and errors that name the key and line.

Prescriptions (:mod:`tiwfs.optics.raytrace.prescription`) and layout designs (``configurations``)
are TOML files whose lengths and angles carry their unit (``"-11.04002286 m"``,
``"0.1 deg"``), converted here to SI floats with astropy.  Every error names the key (its
dotted path, tables of an array numbered from 1), the offending value and the line of the
file it came from.
"""

from __future__ import annotations

import difflib
import math
import re
import tomllib
from collections.abc import Iterable, Mapping
from pathlib import Path
from typing import Any

import astropy.units as u

#: The wavelengths an input file may give, metres: the ultraviolet to the thermal infrared.
#: Outside it a value is far likelier a unit slip (``"632.8 m"``) than an instrument.
WAVELENGTHS = (100e-9, 30e-6)
#: The longest length an input file may give, metres (a million kilometres): beyond any
#: instrument, and far enough from overflow that squares and products of lengths stay finite.
LONGEST = 1e9
#: The shortest non-zero length an input file may give, metres (a picometre, a hundredth of
#: an atom): below it a value is a slip (``"1e-300 m"``) whose reciprocal or square overflows.
SHORTEST = 1e-12


class InputError(ValueError):
    """Bad value or key in an input file; the message says which, where and why."""


class TomlDocument:
    """A parsed TOML file that can locate its keys' lines for error messages.

    Parameters
    ----------
    text : str
        File contents.
    source : str
        File name shown in messages.
    """

    def __init__(
        self, text: str, source: str = "<string>", wavelengths: tuple[float, float] | None = None
    ) -> None:
        self.source = source
        # The wavelength range the user allowed (--wavelength-limits, a study's key) over the
        # file's own ``wavelength_limits`` key and :data:`WAVELENGTHS`.
        self.wavelengths = wavelengths
        self.lines = text.splitlines()
        try:
            self.data = tomllib.loads(text)
        except tomllib.TOMLDecodeError as error:
            raise InputError(f"{source}: not valid TOML: {error}") from None

    @classmethod
    def read(cls, path: str | Path, wavelengths: tuple[float, float] | None = None) -> TomlDocument:
        """Parse the file at ``path``; ``wavelengths``: the allowed range, if the user widened
        :data:`WAVELENGTHS` (it takes precedence over the file's ``wavelength_limits``)."""
        path = Path(path)
        if not path.is_file():
            raise InputError(f"{path}: no such file")
        return cls(read_text(path), str(path), wavelengths)

    def line_of(self, key: str, table: str | None = None, index: int | None = None) -> int | None:
        """1-based line of ``key`` at the top level or in table ``index`` of array ``table``."""
        start = 0
        if table is not None:
            if index is None:  # a plain [table]
                header = re.compile(rf"^\s*\[\s*{re.escape(table)}\s*\]")
                index = 0
            else:  # the index-th [[table]] of an array of tables
                header = re.compile(rf"^\s*\[\[\s*{re.escape(table)}\s*\]\]")
            starts = [i for i, line in enumerate(self.lines) if header.match(line)]
            if index >= len(starts):
                return None
            start = starts[index]
        # A table's keys run up to the next header; the top level's up to the first one.
        body = start + 1 if table is not None else 0
        headers = (i for i, line in enumerate(self.lines) if line.lstrip().startswith("["))
        stop = next((i for i in headers if i >= body), len(self.lines))
        pattern = re.compile(rf"^\s*{re.escape(key)}\s*=")
        for number in range(start, stop):
            if pattern.match(self.lines[number]):
                return number + 1
        return start + 1 if table is not None else None

    def error(
        self, key: str, value: Any, why: str, table: str | None = None, index: int | None = None
    ) -> InputError:
        """An :class:`InputError` naming the key, the value and its line."""
        line = self.line_of(key, table, index)
        where = f"{self.source}" + (f", line {line}" if line else "")
        return InputError(f"{where}: {_name(key, table, index)} = {value!r}: {why}")


def read_text(path: str | Path) -> str:
    """The UTF-8 text of an input file; an :class:`InputError` names the file and the byte
    that is not UTF-8 (a binary or Latin-1 file), or why it cannot be read."""
    try:
        return Path(path).read_text(encoding="utf-8")
    except UnicodeDecodeError as error:
        raise InputError(
            f"{path}: not a UTF-8 text file (byte {error.object[error.start]:#04x} at offset "
            f"{error.start}); save it as UTF-8"
        ) from None
    except OSError as error:
        raise InputError(f"{path}: cannot be read ({error.strerror})") from None


def _is_number(value: Any) -> bool:
    """True for a TOML integer or float (``true`` and ``false`` are not numbers)."""
    return isinstance(value, int | float) and not isinstance(value, bool)


def _name(key: str, table: str | None, index: int | None) -> str:
    """Dotted name of a key: ``key``, ``table.key`` or ``table[k].key`` (k from 1)."""
    if table is None:
        return key
    return f"{table}.{key}" if index is None else f"{table}[{index + 1}].{key}"


class Section:
    """One table of a :class:`TomlDocument` (the top level, or one table of an array).

    Values are read with :meth:`length`, :meth:`angle`, :meth:`number` and friends, each
    recording the key as used; :meth:`reject_unknown` then names any key not read.
    """

    def __init__(
        self,
        document: TomlDocument,
        values: Mapping[str, Any],
        table: str | None = None,
        index: int | None = None,
    ) -> None:
        self.document, self.values, self.table, self.index = document, values, table, index
        self.used: set[str] = set()

    def error(self, key: str, why: str) -> InputError:
        """An error about ``key`` in this section."""
        return self.document.error(key, self.values.get(key), why, self.table, self.index)

    def with_value(self, key: str, value: Any) -> Section:
        """A section of the same table holding only ``key = value``.

        Reads one entry of a list or inline-table value with the typed readers
        (``section.with_value("field_angles", entry).angle("field_angles")``); its errors name
        ``key`` in this table, at this table's line.
        """
        return Section(self.document, {key: value}, self.table, self.index)

    def has(self, key: str) -> bool:
        """Whether ``key`` is given."""
        return key in self.values

    def raw(self, key: str, default: Any = None, required: bool = False) -> Any:
        """The value as written, marking the key as used."""
        self.used.add(key)
        if key not in self.values:
            if required:
                raise self.missing(key)
            return default
        return self.values[key]

    def missing(self, key: str, hint: str = "") -> InputError:
        """The error for the absent required ``key`` (``hint`` follows its name): a key given
        instead that is not read and looks like it (``baseline_m`` for ``baseline``) is named
        with its line, as a likely misspelling."""
        message = (
            f"{self.document.source}: missing required key {_name(key, self.table, self.index)}"
        )
        unread = [given for given in self.values if given not in self.used]
        close = difflib.get_close_matches(key, unread, n=1)
        if close:
            line = self.document.line_of(close[0], self.table, self.index)
            at = f" (line {line})" if line else ""
            given = _name(close[0], self.table, self.index)
            hint += f"; the file gives {given}{at}: did you mean {key}?"
        return InputError(message + hint)

    def quantity(
        self,
        key: str,
        unit: u.UnitBase,
        default: Any = None,
        required: bool = False,
        minimum: float | None = None,
        maximum: float | None = None,
        infinite: bool = False,
        strict: bool = False,
    ) -> float | None:
        """A value with a unit, as a finite SI float in ``unit``, within the given bounds
        (``strict``: the minimum excluded; for a length, within +-:data:`LONGEST` by default).

        A length written without its unit is refused unless it is 0 (or, with ``infinite``,
        ``"inf"``), the only numbers that mean the same in every unit: ``632.8`` could be
        nanometres or metres.  ``infinite`` also allows +-inf (a flat surface's radius).
        """
        written = key in self.values
        value = self.raw(key, default, required)
        if value is None:
            return None
        if not written:  # a default stands in: it is the caller's, already SI
            return float(value)
        if isinstance(value, str):
            try:
                quantity = u.Quantity(value)
            except (ValueError, TypeError) as error:
                raise self.error(key, f"not a quantity ({error})") from None
        elif _is_number(value):
            quantity = u.Quantity(self._float(key, value))
        else:
            raise self.error(key, f"expected a string such as '1.5 {unit}'")
        length = unit.physical_type == "length"
        if quantity.unit == u.dimensionless_unscaled and unit != u.dimensionless_unscaled:
            self._bounded(key, float(quantity.value), None, None, infinite)  # NaN first
            # A bare length is ambiguous (nm or m?); a bare coefficient is SI, as documented.
            if length and quantity.value != 0 and not (infinite and math.isinf(quantity.value)):
                raise self.error(key, f"a value in {unit} needs its unit, e.g. '{value} {unit}'")
            quantity = quantity.value * unit
        try:
            number = float(quantity.to_value(unit))
        except u.UnitConversionError:
            raise self.error(
                key, f"the unit {quantity.unit} is not convertible to {unit}"
            ) from None
        if length:  # a slip such as '1e300 m' must not overflow
            minimum = -LONGEST if minimum is None else minimum
            maximum = LONGEST if maximum is None else maximum
            if 0 < abs(number) < SHORTEST:
                raise self.error(key, f"must be 0 or at least {SHORTEST:g} m in size")
        return self._bounded(key, number, minimum, maximum, infinite, f" {unit}", strict)

    def _float(self, key: str, value: int | float) -> float:
        """A TOML number as a float; an integer too large for one is an error, not an
        OverflowError."""
        try:
            return float(value)
        except OverflowError:
            raise self.error(key, "is too large a number") from None

    def _bounded(
        self,
        key: str,
        value: float,
        minimum: float | None,
        maximum: float | None,
        infinite: bool = False,
        unit: str = "",
        strict: bool = False,
    ) -> float:
        """``value`` if it is finite (or +-inf with ``infinite``) and within the bounds
        (``strict``: the minimum excluded); an error naming the limit otherwise."""
        if math.isnan(value) or (math.isinf(value) and not infinite):
            raise self.error(key, "must be a finite number")
        if math.isinf(value):  # allowed: the bounds are those of the finite values
            return value
        if minimum is not None and (value < minimum or (strict and value == minimum)):
            raise self.error(key, f"must be {'>' if strict else '>='} {minimum:g}{unit}")
        if maximum is not None and value > maximum:
            raise self.error(key, f"must be <= {maximum:g}{unit}")
        return value

    def length(self, key: str, *args: Any, **bounds: Any) -> float | None:
        """A length in metres: :meth:`quantity` in ``u.m``, within +-:data:`LONGEST` unless
        bounded otherwise."""
        return self.quantity(key, u.m, *args, **bounds)

    def wavelength(self, key: str, default: Any = None, required: bool = False) -> float | None:
        """A wavelength in metres, within :data:`WAVELENGTHS` or the range the user allowed
        (:meth:`wavelength_limits`)."""
        # No cap here but the range below, whose message says how to widen it.
        value = self.length(key, default, required, minimum=0.0, maximum=math.inf)
        low, high = self.document.wavelengths or WAVELENGTHS
        if self.has(key) and value is not None and not low <= value <= high:
            raise self.error(
                key,
                f"must lie in [{low:g} m, {high:g} m]; to allow it, give the file "
                f'wavelength_limits = ["LOW", "HIGH"] (or tiwfs --wavelength-limits)',
            )
        return value

    def wavelength_limits(self) -> tuple[float, float]:
        """The range of wavelengths this file may give: the ``wavelength_limits = ["10 nm",
        "1 mm"]`` key of this (top-level) section, unless the user gave one on the command line,
        else :data:`WAVELENGTHS`."""
        value = self.raw("wavelength_limits")
        if value is not None:
            if not (isinstance(value, list) and len(value) == 2):
                raise self.error(
                    "wavelength_limits", 'expected ["LOW", "HIGH"], e.g. ["10 nm", "1 mm"]'
                )
            entry = self.with_value
            low, high = (entry("wavelength_limits", v).length("wavelength_limits") for v in value)
            if not 0 < low < high:
                raise self.error("wavelength_limits", "expected 0 < LOW < HIGH")
            if self.document.wavelengths is None:
                self.document.wavelengths = (low, high)
        return self.document.wavelengths or WAVELENGTHS

    def angle(self, key: str, default: Any = None, required: bool = False) -> float | None:
        """A finite angle in radians; a bare number (or a string without a unit) is in
        degrees."""
        value = self.raw(key, default, required)
        if isinstance(value, str):
            try:
                bare = u.Quantity(value).unit == u.dimensionless_unscaled
            except (ValueError, TypeError):
                bare = False  # quantity() below names the error
            if bare:
                value = float(u.Quantity(value).value)
        if _is_number(value):
            angle = float(u.Quantity(value, u.deg).to_value(u.rad))
            return self._bounded(key, angle, None, None)
        return self.quantity(key, u.rad, default, required)

    def number(
        self,
        key: str,
        default: float | None = None,
        required: bool = False,
        minimum: float | None = None,
        strict: bool = False,
        maximum: float | None = None,
    ) -> float | None:
        """A finite dimensionless number, optionally bounded (``strict``: minimum excluded)."""
        value = self.raw(key, default, required)
        if value is None:
            return None
        if not _is_number(value):
            raise self.error(key, "expected a number")
        return self._bounded(key, self._float(key, value), minimum, maximum, strict=strict)

    def integer(
        self,
        key: str,
        default: int | None = None,
        required: bool = False,
        minimum: int = 0,
        maximum: int | None = None,
    ) -> int | None:
        """A whole number (a count, a seed) in ``[minimum, maximum]``: ``2.5`` is refused, not
        rounded, and ``maximum`` caps what a count may make the program allocate."""
        value = self.raw(key, default, required)
        if value is None:
            return None
        if not _is_number(value):
            raise self.error(key, "expected a whole number")
        self._bounded(key, self._float(key, value), minimum, maximum)
        if isinstance(value, float) and not value.is_integer():
            raise self.error(key, "expected a whole number")
        return int(value)

    def text(self, key: str, default: str | None = None, required: bool = False) -> str | None:
        """A string (a name): ``name = nan`` is a slip, not a name."""
        value = self.raw(key, default, required)
        if value is not None and not isinstance(value, str):
            raise self.error(key, "expected a string in quotes")
        return value

    def boolean(self, key: str, default: bool = False) -> bool:
        """A ``true`` / ``false`` value."""
        value = self.raw(key, default)
        if not isinstance(value, bool):
            raise self.error(key, "expected true or false")
        return value

    def choice(self, key: str, options: Iterable[str], default: str | None = None) -> str | None:
        """One of a fixed set of strings."""
        options = tuple(options)
        value = self.raw(key, default)
        if value is not None and value not in options:
            raise self.error(key, f"expected one of {', '.join(map(repr, options))}")
        return value

    def subtable(self, key: str, required: bool = False) -> Section:
        """A sub-table ``[key]`` of the top level as its own section (empty when absent)."""
        values = self.raw(key, {}, required)
        if not isinstance(values, dict):
            raise self.error(key, f"expected a [{key}] table")
        return Section(self.document, values, key)

    def reject_unknown(self) -> None:
        """Raise for the first key that no reader asked for (a typo, an unsupported option)."""
        for key in self.values:
            if key not in self.used:
                allowed = ", ".join(sorted(self.used))
                raise self.error(key, f"unknown key; the keys read here are {allowed}")
