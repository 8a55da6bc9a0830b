"""How tiwfs is packaged: the installed packages, the ``tiwfs.`` imports, the entry points.

The folders ``optics/``, ``configurations/`` and ``analysis/`` install as ``tiwfs.optics``,
``tiwfs.configurations`` and ``tiwfs.analysis`` (pyproject ``package-dir``); ``tiwfs`` itself is
an implicit namespace holding only ``__main__``.
"""

import importlib
import importlib.metadata
import subprocess
import sys
import tomllib
from pathlib import Path

import pytest
from source_scan import ROOT, TOP_PACKAGES, imported_modules, python_files

from tiwfs.optics import ROOMS

#: Where an import of a bare ``optics``, ``configurations`` or ``analysis`` must not appear.
SOURCE_FOLDERS = (*TOP_PACKAGES, "tests", "benchmarks")


def package_folders() -> dict[str, Path]:
    """Every folder with an ``__init__.py`` under the three top folders, by its import name."""
    return {
        "tiwfs." + ".".join(init.parent.relative_to(ROOT).parts): init.parent
        for top in TOP_PACKAGES
        for init in sorted((ROOT / top).rglob("__init__.py"))
    }


def test_pyproject_lists_exactly_the_package_folders():
    setuptools = tomllib.loads((ROOT / "pyproject.toml").read_text())["tool"]["setuptools"]
    assert sorted(setuptools["packages"]) == sorted(["tiwfs", *package_folders()])
    assert setuptools["package-dir"] == {
        "tiwfs": ".",
        **{f"tiwfs.{top}": top for top in TOP_PACKAGES},
    }
    assert not (ROOT / "__init__.py").exists()  # tiwfs stays an implicit namespace


def test_no_bare_top_level_package_import():
    offenders = {
        str(path.relative_to(ROOT)): sorted(bare)
        for path in [*python_files(*SOURCE_FOLDERS), ROOT / "__main__.py"]
        if (bare := {name for name in imported_modules(path) if name.split(".")[0] in TOP_PACKAGES})
    }
    assert not offenders, f"import these as tiwfs.NAME: {offenders}"


@pytest.mark.parametrize("package", sorted(package_folders()))
def test_every_package_has_a_docstring_and_a_curated_all(package):
    module = importlib.import_module(package)
    doc = module.__doc__ or ""
    assert len(doc.split()) >= 10 and "pending" not in doc, f"{package} needs a true docstring"
    assert module.__all__, f"{package} has an empty __all__"
    assert len(set(module.__all__)) == len(module.__all__)
    namespace = {}
    exec(f"from {package} import *", namespace)  # every listed name resolves
    assert set(module.__all__) <= set(namespace)


@pytest.mark.parametrize(
    "package",
    ["tiwfs.optics", *(f"tiwfs.optics.{room}" for room in ROOMS), "tiwfs.configurations"],
)
def test_re_exported_names_come_from_the_package_and_shadow_no_module(package):
    module = importlib.import_module(package)
    folder = package_folders()[package]
    submodules = {path.stem for path in folder.glob("*.py")} | {
        path.parent.name for path in folder.glob("*/__init__.py")
    }
    for name in module.__all__:
        value = getattr(module, name)
        # A name equal to a submodule's would be replaced by the module once it is imported.
        assert name not in submodules, name
        if hasattr(value, "__module__"):
            assert value.__module__.startswith(package + "."), (name, value.__module__)


# tiwfs.analysis.cli lists its entry points instead; its modules are its COMMANDS.
@pytest.mark.parametrize(
    "package",
    [
        name
        for name in package_folders()
        if name.startswith("tiwfs.analysis") and name != "tiwfs.analysis.cli"
    ],
)
def test_analysis_packages_list_their_modules(package):
    folder = package_folders()[package]
    modules = {path.stem for path in folder.glob("*.py") if not path.stem.startswith("_")}
    modules |= {path.parent.name for path in folder.glob("*/__init__.py")}
    assert sorted(importlib.import_module(package).__all__) == sorted(modules)


def test_python_dash_m_tiwfs_runs_the_command_line():
    done = subprocess.run(
        [sys.executable, "-m", "tiwfs", "--help"], capture_output=True, text=True, cwd=ROOT
    )
    assert done.returncode == 0, done.stderr
    assert done.stdout.startswith("usage: tiwfs")
    for command in ("paper", "simulate", "retrieve", "tolerance", "layout", "trace", "bench"):
        assert command in done.stdout


def test_the_console_script_prints_the_metadata_version():
    script = Path(sys.executable).with_name("tiwfs")
    if not script.exists():
        pytest.skip(f"no tiwfs console script beside {sys.executable}")
    done = subprocess.run([str(script), "--version"], capture_output=True, text=True)
    assert done.returncode == 0, done.stderr
    assert done.stdout == f"tiwfs {importlib.metadata.version('tiwfs')}\n"


def test_the_version_is_readable_from_python():
    import tiwfs.analysis

    assert tiwfs.analysis.__version__ == importlib.metadata.version("tiwfs")
    with pytest.raises(AttributeError, match="no_such_name"):
        tiwfs.analysis.no_such_name  # noqa: B018


def test_the_data_files_ship_by_their_globs_alone():
    # include-package-data is off (setuptools would otherwise warn that the examples and
    # templates folders look like packages absent from ``packages``), so each data file must
    # match a package-data glob of its package, or it would be left out of the wheel.
    setuptools = tomllib.loads((ROOT / "pyproject.toml").read_text())["tool"]["setuptools"]
    assert setuptools["include-package-data"] is False
    folders, checked = package_folders(), 0
    for top in TOP_PACKAGES:
        for path in sorted((ROOT / top).rglob("*/*")):
            if not (path.is_file() and path.parent.name in ("examples", "templates")):
                continue
            package = "tiwfs." + ".".join(path.parent.parent.relative_to(ROOT).parts)
            globs = setuptools["package-data"].get(package, [])
            relative = path.relative_to(folders[package])
            assert any(relative.match(glob) for glob in globs), f"{path} would not ship"
            checked += 1
    assert checked >= 9  # the seven example TOML files, the template and its stylesheet
