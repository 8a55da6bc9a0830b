"""A seeded mutation generator of input files, for the fuzz test of the TOML readers.

Each mutant is a shipped example with one edit a careful adversary would make: a
``key = value`` line given another value (NaN, infinities, huge, negative, zero,
fractional, a bare number where a length is meant, a wrong unit, a wrong type), a line
deleted or repeated, the file truncated, or a byte that is not UTF-8 written into it.
"""

from __future__ import annotations

import random
import re
from collections.abc import Iterator
from dataclasses import dataclass

#: Values that replace a ``key = value`` line's value.  ``invalid``: no key of any shipped
#: file accepts it (``inf`` is a flat surface's radius, so it is not listed here).
VALUES = {
    "nan": True, "-nan": True, '"nan m"': False, '"nan"': False,
    "inf": False, "-inf": False, '"inf m"': False, "1e300": False, '"1e300 m"': False,
    "-1": False, "0": False, "2.5": False, "0.5": False, "1e9": False, "128.5": False,
    '"632.8"': False, "632.8": False, '"1 s"': False, '"-6 nm"': False, '"2 um"': False,
    '"1 m"': False, '"1 mm"': False, '"abc"': False, "true": False, "[]": False, "{}": False,
    '"1 arcsec"': False, "1" + "0" * 30: False, "-1" + "0" * 30: False,
    '"NaN nm"': False, '"1e-300 m"': False, '"1e-12 m"': False, '"-0 m"': False, '"1 km"': False,
    '"1 rad"': False, '"1 parsec"': False, '"632.8 nm nm"': False, "1e-9": False, "3": False,
    "-0.0": False, '"1e9 m"': False, '"1 deg"': False,
}  # fmt: skip

ASSIGNMENT = re.compile(r"^(\s*[A-Za-z0-9_]+\s*=\s*)(.+?)\s*(#.*)?$")


@dataclass(frozen=True)
class Mutant:
    """One mutated file: its bytes, what was done, and whether it is invalid for sure."""

    data: bytes
    edit: str
    invalid: bool


def mutants(text: str, count: int, seed: int) -> Iterator[Mutant]:
    """``count`` mutants of ``text``, the same ones for the same ``seed``."""
    rng = random.Random(seed)
    lines = text.splitlines()
    assignments = [i for i, line in enumerate(lines) if ASSIGNMENT.match(line)]
    for _ in range(count):
        kind = rng.choices(("value", "delete", "repeat", "truncate", "bytes"), (8, 2, 1, 1, 1))[0]
        if kind == "truncate":
            cut = rng.randrange(len(text))
            yield Mutant(text[:cut].encode(), f"truncated at {cut}", False)
        elif kind == "bytes":
            at = rng.randrange(len(text))
            data = text[:at].encode() + bytes([rng.randrange(0x80, 0x100)]) + text[at:].encode()
            yield Mutant(data, f"a non-UTF-8 byte at {at}", True)
        else:
            number = rng.choice(assignments)
            edited = list(lines)
            if kind == "value":
                value = rng.choice(list(VALUES))
                head = ASSIGNMENT.match(lines[number]).group(1)
                edited[number] = head + value
                edit, invalid = f"line {number + 1} = {value}", VALUES[value]
            elif kind == "delete":
                del edited[number]
                edit, invalid = f"line {number + 1} deleted", False
            else:
                edited.insert(number, lines[number])  # TOML refuses a key given twice
                edit, invalid = f"line {number + 1} repeated", True
            yield Mutant(("\n".join(edited) + "\n").encode(), edit, invalid)
