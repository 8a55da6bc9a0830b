"""The documentation names files and tests that exist.

``docs/*.md`` and ``README.md`` cite source files (``optics/retrieval/retriever.py``) and the tests
that pin a statement (``tests/optics/test_sign_conventions.py::test_...``).  A moved module or a
renamed test must take its citations along, or the docs would point at nothing.
"""

from __future__ import annotations

import ast
import re
from functools import cache
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PAGES = sorted((ROOT / "docs").rglob("*.md")) + [ROOT / "README.md"]
#: A repository path to a Python file, optionally followed by ``::test_name``.
CITATION = re.compile(
    r"(?<![\w/.])((?:optics|configurations|analysis|tests|benchmarks)/[\w/]+\.py)(?:::(\w+))?"
)


@cache
def _test_names(path: Path) -> frozenset[str]:
    tree = ast.parse(path.read_text())
    return frozenset(
        node.name
        for node in ast.walk(tree)
        if isinstance(node, ast.FunctionDef | ast.AsyncFunctionDef | ast.ClassDef)
    )


def _citations(page: Path) -> list[tuple[int, str, str | None]]:
    found = []
    for number, line in enumerate(page.read_text().splitlines(), start=1):
        found += [(number, m.group(1), m.group(2)) for m in CITATION.finditer(line)]
    return found


@pytest.mark.parametrize("page", PAGES, ids=lambda page: page.name)
def test_cited_files_and_tests_exist(page):
    missing = []
    for number, path, test in _citations(page):
        target = ROOT / path
        if not target.is_file():
            missing.append(f"{page.name}:{number}: {path} does not exist")
        elif test is not None and test not in _test_names(target):
            missing.append(f"{page.name}:{number}: {path} has no {test}")
    assert not missing, "\n".join(missing)


@pytest.mark.parametrize("page", PAGES, ids=lambda page: page.name)
def test_no_number_is_quoted_as_measured_while_writing_the_page(page):
    # Issue 24: such numbers could be neither rerun nor checked; a page names the script in
    # benchmarks/ that reprints them instead (cited, so the test above checks it exists).
    stale = [
        f"{page.name}:{number}: {line.strip()}"
        for number, line in enumerate(page.read_text().splitlines(), start=1)
        if re.search(r"while writing (?:this|the) page", line, re.IGNORECASE)
    ]
    assert not stale, "\n".join(stale)


def test_the_comparisons_faint_light_shack_hartmann_range_is_its_tables():
    # Issue 24: the text quoted 0.012 to 0.07 waves beside a table reading 0.016 to 0.040.
    text = (ROOT / "docs" / "comparison.md").read_text()
    # The first table of the page (model frames, benchmarks/comparison_tables.py writes it).
    faint = text[text.index("| **1e+05 photons** |") :]
    row = next(
        line for line in faint.splitlines() if line.startswith("| Shack-Hartmann 16x16 zonal |")
    )
    cells = [cell.strip() for cell in row.strip("|").split("|")]
    continuous = [float(cells[k]) for k in (1, 2, 4)]  # cases 1, 2 and 4 (3 is segmented)
    quoted = f"still measures {min(continuous):.3f} to {max(continuous):.3f} waves (zonal)"
    assert quoted in " ".join(text.split())
