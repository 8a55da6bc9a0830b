"""The top level of a ``tiwfs optimize`` study file as a
:class:`~tiwfs.optics.io.toml_input.Section` whose errors name the file's lines (the sensor and
realignment study readers start from it)."""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path

from tiwfs.optics.io.toml_input import Section, TomlDocument


def study_section(study: Mapping | TomlDocument, study_path: Path) -> Section:
    """The study's top level as a :class:`Section` whose errors name lines of the file:
    ``study`` is the parsed document (as ``tiwfs optimize`` passes it) or its data."""
    if isinstance(study, TomlDocument):
        return Section(study, study.data)
    return Section(TomlDocument.read(study_path), study)
