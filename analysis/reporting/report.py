"""Tolerance and trade-study reports for design reviews: one HTML file plus JSON and CSV.

:func:`write_report` writes, under one output folder::

    report.html       one self-contained page: contents, "how to read", sections with
                      tables and figures, the inputs echoed verbatim, software and seed
    results.json      the caller's results plus the same metadata, for scripts
    tables/NAME.csv   one CSV per table, full precision, units in the header row

The HTML file needs nothing beside it: the CSS is inline, figures are PNGs embedded as
``data:image/png;base64`` URIs, and no script, font or style sheet is fetched. It prints
cleanly (figures and tables are not split across pages). It comes from the Jinja2 template
``templates/report.html.j2`` (:mod:`tiwfs.analysis.reporting.page`), which escapes every piece
of caller text; section text is a small Markdown subset (see :class:`Section`).

Numbers in the HTML tables are rounded for reading (see :class:`Table`); the CSV files and
``results.json`` keep full precision (NaN and infinity are ``null`` there: strict JSON has no
NaN, see :mod:`tiwfs.analysis.json_values`).
"""

from __future__ import annotations

import csv
import datetime as _dt
import hashlib
import io
import json
import os
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

from tiwfs.analysis.json_values import json_value
from tiwfs.analysis.reporting.cells import csv_cell, format_column
from tiwfs.analysis.reporting.content import PNG_SIGNATURE, Figure, Section, Table, slug
from tiwfs.analysis.reporting.page import figure_view, render_page, table_view, text_markup
from tiwfs.analysis.reporting.provenance import software_versions

# Text files are written whole or not at all (the FITS writers share the same function).
from tiwfs.optics.io.atomic_files import write_text_atomically as write_atomically

__all__ = [
    "PNG_SIGNATURE",
    "Figure",
    "Section",
    "Table",
    "format_column",
    "software_versions",
    "write_atomically",
    "write_report",
]


class _TableFiles:
    """The CSV files of a report's tables: unique names, written in report order."""

    def __init__(self, out: Path):
        self.out = out
        self.written: dict[str, Path] = {}  # path relative to ``out`` -> path
        self.listing: list[dict[str, Any]] = []  # the tables as results.json lists them

    def write(self, table: Table, label: str) -> str:
        """Write ``table`` to ``tables/NAME.csv`` (``-2``, ``-3``... for a repeated title)."""
        name, stem, k = table.csv_name, table.csv_name, 2
        while f"tables/{name}.csv" in self.written:
            name, k = f"{stem}-{k}", k + 1
        relative = f"tables/{name}.csv"
        path = self.out / relative
        buffer = io.StringIO(newline="")
        writer = csv.writer(buffer)
        writer.writerow(table.headers())
        writer.writerows([csv_cell(v) for v in row] for row in table.rows)
        write_atomically(path, buffer.getvalue())
        self.written[relative] = path
        units = table.units or [""] * len(table.columns)
        self.listing.append(
            {"label": label, "title": table.title, "csv": relative, "columns": table.columns,
             "units": units}
        )  # fmt: skip
        return relative

    def remove_stale(self) -> None:
        """Remove CSV files in ``tables/`` that this report did not write."""
        for stale in (self.out / "tables").glob("*.csv"):
            if f"tables/{stale.name}" not in self.written:
                stale.unlink()


def _section_view(number: int, section: Section, files: _TableFiles) -> dict[str, Any]:
    """Section ``number`` as the template shows it; writes its tables' CSV files."""
    tables = []
    for t, table in enumerate(section.tables, start=1):
        label = f"Table {number}.{t}"
        tables.append(table_view(table, label, f"t{number}-{t}", files.write(table, label)))
    figures = [
        figure_view(figure, f"Figure {number}.{f}", f"f{number}-{f}")
        for f, figure in enumerate(section.figures, start=1)
    ]
    return {
        "anchor": f"s{number}-{slug(section.title)}".rstrip("-"),
        "heading": f"{number}. {section.title}",
        "text": text_markup(section.text) if section.text else "",
        "tables": tables,
        "figures": figures,
    }


def _tiwfs_text(versions: Mapping[str, str]) -> str:
    """The version for the report's header: the installed one, and the git commit of the
    source tree where there is one (an installed wheel has none to name)."""
    source = versions["tiwfs_source"]
    commit = "" if source == "unknown" else f"git {source}"
    if versions["tiwfs"] == "not installed":  # imported from a source tree
        return f"source tree, {commit or 'commit unknown'}"
    return versions["tiwfs"] + (f" ({commit})" if commit else "")


def write_report(
    out_dir: str | os.PathLike,
    title: str,
    summary: str,
    sections: Sequence[Section],
    inputs_text: str,
    inputs_name: str = "inputs",
    seed: int | None = None,
    results: Mapping[str, Any] | None = None,
    *,
    created: _dt.datetime | None = None,
    seed_text: str | None = None,
) -> dict[str, Path]:
    """Write ``report.html``, ``results.json`` and ``tables/*.csv`` under ``out_dir``.

    Parameters
    ----------
    out_dir : path
        Created if needed. CSV files already in ``out_dir/tables`` that this report does not
        write are removed, so the folder always matches the report.
    title : str
        The report title (the page heading and the HTML ``<title>``).
    summary : str
        The "How to read this report" text, written for someone who has not seen the study:
        what was varied, what the main table or figure answers, the conclusion. Same text
        rules as :attr:`Section.text`.
    sections : sequence of Section
        The body of the report, numbered 1, 2, ...
    inputs_text : str
        The input file (design TOML, tolerance spec) exactly as read; echoed verbatim.
    inputs_name : str
        Its name or path as the reader should know it.
    seed : int or None
        The random seed of the study; ``None`` says the run was not seeded.
    results : mapping, optional
        JSON-like data for ``results.json`` (see :func:`~tiwfs.analysis.json_values.json_value`:
        numpy arrays and scalars are converted, NaN and infinity become ``null``).
    created : datetime, optional
        The report time; now (UTC) by default. Pass one for byte-reproducible output.
    seed_text : str, optional
        What the report shows as the seed, in place of the default ``str(seed)`` (or, for
        ``seed=None``, "not seeded: reruns may differ"): a study that draws nothing at random
        says so here.

    Returns
    -------
    dict of str to Path
        Keyed by path relative to ``out_dir``: ``"report.html"``, ``"results.json"`` and one
        ``"tables/NAME.csv"`` per table, in report order.
    """
    out = Path(out_dir)
    (out / "tables").mkdir(parents=True, exist_ok=True)
    created = created or _dt.datetime.now(_dt.UTC).replace(microsecond=0)
    seed = None if seed is None else int(seed)
    if seed_text is None:
        seed_text = str(seed) if seed is not None else "none (not seeded: reruns may differ)"
    versions = software_versions()
    inputs = {"name": inputs_name, "sha256": hashlib.sha256(str(inputs_text).encode()).hexdigest()}
    files = _TableFiles(out)
    views = [_section_view(s, section, files) for s, section in enumerate(sections, start=1)]
    files.remove_stale()
    toc = [("how-to-read", "How to read this report")]
    toc += [(view["anchor"], view["heading"]) for view in views]
    toc += [("inputs", "Inputs"), ("software", "Software and seed")]
    software = [("seed", seed_text), ("report created (UTC)", created.isoformat())]
    page = render_page(
        title=title, created=created.isoformat(), seed_text=seed_text,
        tiwfs_text=_tiwfs_text(versions), inputs_name=inputs_name,
        inputs_sha256=inputs["sha256"], inputs_text=inputs_text,
        summary=text_markup(summary) if summary else "", toc=toc, sections=views,
        software=software + list(versions.items()),
    )  # fmt: skip
    document = {
        "title": title, "created": created.isoformat(), "seed": seed, "software": versions,
        "inputs": {**inputs, "text": inputs_text}, "tables": files.listing,
        "results": json_value(results or {}),
    }  # fmt: skip
    paths = {"report.html": out / "report.html", "results.json": out / "results.json"}
    write_atomically(paths["report.html"], page)
    write_atomically(paths["results.json"], json.dumps(document, indent=2, allow_nan=False) + "\n")
    return {**paths, **files.written}
