"""Which kind of ``tiwfs`` input a TOML file is, so that a file given to the wrong command is
named as such ("a tolerance study, read by tiwfs tolerance") rather than as a file of the
right kind missing its first required key."""

from __future__ import annotations

import tomllib
from pathlib import Path

__all__ = ["KINDS", "check_kind"]

#: Each kind of input file: the top-level keys only files of that kind have (any one
#: identifies it), and the commands that read it.
KINDS = {
    "layout design": (("layout",), "tiwfs simulate, layout and trade"),
    "ray-trace prescription": (("surface",), "tiwfs trace"),
    "tolerance study": (("tolerance", "analyses"), "tiwfs tolerance"),
    "optimization study": (("kind",), "tiwfs optimize"),
}


def check_kind(path: str | Path, expected: str) -> None:
    """Refuse a TOML file that is recognisably another kind of input than ``expected`` (a key
    of :data:`KINDS`), naming what it is and the command that reads it.

    A file that cannot be read or parsed, or that is of no recognised kind, passes: its
    loader gives the precise error.

    Raises
    ------
    ValueError
        If ``path`` holds another kind's identifying keys and none of ``expected``'s.
    """
    try:
        keys = tomllib.loads(Path(path).read_text(encoding="utf-8")).keys()
    except (OSError, UnicodeDecodeError, tomllib.TOMLDecodeError):
        return
    if any(key in keys for key in KINDS[expected][0]):
        return
    for kind, (identifying, commands) in KINDS.items():
        if any(key in keys for key in identifying):
            raise ValueError(
                f"{path} is {_article(kind)} (read by {commands}), not {_article(expected)} "
                f"(read by {KINDS[expected][1]})"
            )


def _article(kind: str) -> str:
    return f"{'an' if kind[0] in 'aeiou' else 'a'} {kind}"
