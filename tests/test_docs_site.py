"""The documentation site builds with warnings as errors, API reference and tutorials included.

``mkdocs build --strict`` (mkdocs.yml) fails on a broken link or anchor between the guides, a
docstring griffe cannot parse, or a tutorial block that raises.  The built HTML must hold an
API entry of every public module (their names from the packages' ``__all__``, not from the
pages) and the tutorials' printed results.
"""

from __future__ import annotations

import importlib
import re
import subprocess
import sys
from pathlib import Path

import pytest

from tiwfs.optics import ROOMS

pytest.importorskip("mkdocs", reason="mkdocs is not installed (pip install -e '.[docs]')")
pytest.importorskip("mkdocstrings", reason="mkdocstrings is not installed (the docs extra)")
pytest.importorskip("markdown_exec", reason="markdown-exec is not installed (the docs extra)")

ROOT = Path(__file__).resolve().parents[1]
#: API page -> the packages whose modules it documents (analysis.cli: see docs/api/analysis.md).
API_PAGES = {
    "optics": [
        "tiwfs.optics",
        *(f"tiwfs.optics.{room}" for room in ROOMS),
        "tiwfs.optics.retrieval.reference",
    ],
    "raytrace": [
        "tiwfs.optics.raytrace",
        "tiwfs.optics.raytrace.files",
        "tiwfs.optics.raytrace.kernel",
    ],
    "configurations": ["tiwfs.configurations", "tiwfs.configurations.geometry3d"],
    "analysis": [
        "tiwfs.analysis",
        *(
            f"tiwfs.analysis.{name}"
            for name in ("tolerancing", "execution", "reporting", "paper", "bench")
        ),
    ],
    "optimization": [
        "tiwfs.analysis.optimization",
        *(
            f"tiwfs.analysis.optimization.{name}"
            for name in ("solver", "design", "realign", "sensor")
        ),
    ],
}
SUBPACKAGES = {name for names in API_PAGES.values() for name in names} | {"tiwfs.analysis.cli"}


@pytest.fixture(scope="module")
def site(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("site")
    done = subprocess.run(
        [sys.executable, "-m", "mkdocs", "build", "--strict", "-q", "-d", str(out)],
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=600,
    )
    assert done.returncode == 0, done.stderr[-4000:]
    return out


def _modules(package: str) -> list[str]:
    """The package's public modules (``__all__`` of a lazy package lists names, not only
    modules: keep the ones that are files or subpackages)."""
    folder = Path(importlib.import_module(package).__file__).parent
    return sorted(
        f"{package}.{path.stem}" for path in folder.glob("*.py") if not path.stem.startswith("_")
    )


@pytest.mark.parametrize("page", sorted(API_PAGES))
def test_api_page_has_every_module(site, page):
    html = (site / "api" / page / "index.html").read_text()
    missing = [
        module
        for package in API_PAGES[page]
        for module in _modules(package)
        if module not in SUBPACKAGES and f'id="{module}"' not in html
    ]
    assert not missing, f"api/{page}: no entry for {missing}"


def test_api_renders_numpydoc_parameters(site):
    # Retriever's numpydoc "Parameters" section became a parameter table, not raw text.
    html = (site / "api" / "optics" / "index.html").read_text()
    assert 'id="tiwfs.optics.retrieval.retriever.Retriever"' in html
    start = html.index('id="tiwfs.optics.retrieval.retriever.Retriever"')
    assert "Parameters:" in html[start : start + 20000]


def test_trade_tutorial_ran(site):
    html = (site / "tutorials" / "trade" / "index.html").read_text()
    for layout in ("fizeau", "intermediate", "michelson"):
        assert re.search(rf"{layout} \({layout}_0p5m\.toml\): nominal error [\d.]+ nm RMS", html)
        assert re.search(rf"{layout}: C_A [\d.]+, relative SNR", html)


def test_tolerance_tutorial_ran(site):
    html = (site / "tutorials" / "tolerance" / "index.html").read_text()
    assert "report.html" in html
    assert re.search(r"Monte Carlo: 8 trials, mean [\d.]+ nm, yield \d+ % under 6 nm", html)


def test_math_is_marked_for_mathjax(site):
    html = (site / "methods" / "index.html").read_text()
    assert 'class="arithmatex"' in html


def _loaded_from_elsewhere(html: str) -> list[str]:
    """The scripts and the stylesheets, fonts or icons a page loads from another host."""
    remote = re.compile(r'(?:src|href)="(?:https?:)?//')
    scripts = re.findall(r"<script\b[^>]*>", html)
    links = [tag for tag in re.findall(r"<link\b[^>]*>", html) if "canonical" not in tag]
    return [tag for tag in scripts + links if remote.search(tag)]


def test_the_site_loads_nothing_from_elsewhere_and_ships_mathjax(site):
    # Issue 24: MathJax came from a CDN, so a site read offline showed raw TeX.  Every script
    # and stylesheet a page loads is now a file of the site itself, MathJax and its fonts too.
    offenders = {
        str(page.relative_to(site)): hits
        for page in site.rglob("*.html")
        if (hits := _loaded_from_elsewhere(page.read_text()))
    }
    assert not offenders, offenders
    html = (site / "methods" / "index.html").read_text()
    assert '<script src="../javascripts/mathjax/tex-mml-chtml.js"' in html
    mathjax = site / "javascripts" / "mathjax"
    assert (mathjax / "tex-mml-chtml.js").stat().st_size > 500_000  # the bundle, not a stub
    assert any((mathjax / "output" / "chtml" / "fonts" / "woff-v2").glob("*.woff"))


@pytest.mark.parametrize("tutorial", ["trade", "tolerance", "optimize"])
def test_each_tutorial_shows_the_figure_it_makes(site, tutorial):
    # Issue 24: the tutorials printed their numbers but showed no figure.  A PNG drawn at
    # build time (its base64 starts with PNG's signature) is on each page.
    html = (site / "tutorials" / tutorial / "index.html").read_text()
    assert re.search(r'<img src="data:image/png;base64,iVBORw0KGgo[A-Za-z0-9+/=]{2000,}"', html)
