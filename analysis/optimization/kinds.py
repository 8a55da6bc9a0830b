"""The study kinds of ``tiwfs optimize`` and the module of this package whose ``run_study``
runs each (imported by name only when a study of that kind runs)."""

from __future__ import annotations

from pathlib import Path

from tiwfs.optics.io.toml_input import Section, TomlDocument

#: Study kinds and the module (of this package) whose ``run_study`` runs each.
KIND_MODULES = {"design": "design.run", "sensor": "sensor.run", "realign": "realign.run"}


KINDS = tuple(KIND_MODULES)


def read_kind(path: str | Path) -> tuple[str, TomlDocument]:
    """The study's ``kind`` and its parsed document."""
    document = TomlDocument.read(path)
    kind = Section(document, document.data).choice("kind", KINDS, "design")
    return kind, document
