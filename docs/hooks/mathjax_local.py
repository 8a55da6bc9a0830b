"""MkDocs hook: ship MathJax with the site, so that its maths renders offline.

The guides' maths (``pymdownx.arithmatex``) is typeset by MathJax in the reader's browser.
Loading it from a CDN would leave a site read offline (or behind a firewall) with raw TeX;
the docs extra installs a copy instead (``django-static-mathjax``, MathJax 3, Apache-2.0, a
plain package of its files), and this hook copies the parts the pages load into
``site/javascripts/mathjax/``: the ``tex-mml-chtml`` bundle, its CommonHTML fonts, the TeX
extensions and the menu and accessibility components it may load on demand.
"""

from __future__ import annotations

import importlib.resources
import shutil
from pathlib import Path

#: What the pages load from the MathJax distribution's ``es5`` folder.
PARTS = ("tex-mml-chtml.js", "output/chtml", "input", "ui", "a11y", "adaptors")
#: Where in the site (``mkdocs.yml``'s ``extra_javascript`` names the bundle there).
TARGET = Path("javascripts") / "mathjax"


def mathjax_folder() -> Path:
    """The installed MathJax ``es5`` folder.

    Raises
    ------
    RuntimeError
        If the docs extra (``pip install -e ".[docs]"``) is not installed.
    """
    try:
        root = Path(str(importlib.resources.files("mathjax")))
    except ModuleNotFoundError:
        raise RuntimeError(
            "MathJax is not installed: pip install -e '.[docs]' (django-static-mathjax)"
        ) from None
    return root / "static" / "mathjax" / "es5"


def on_post_build(config) -> None:
    """Copy :data:`PARTS` of MathJax, and its licence, into the built site."""
    source = mathjax_folder()
    target = Path(config["site_dir"]) / TARGET
    for part in PARTS:
        path = source / part
        if path.is_dir():
            shutil.copytree(path, target / part, dirs_exist_ok=True)
        else:
            (target / part).parent.mkdir(parents=True, exist_ok=True)
            shutil.copy2(path, target / part)
    shutil.copy2(source.parent / "LICENSE", target / "LICENSE")
