"""The shape of the library: no import cycle, small modules, package folders a reader can scan.

Every import statement counts (inside functions and under ``TYPE_CHECKING`` too, relative ones
resolved): a cycle that only a function-level import breaks at run time still ties the two
modules into one unit that cannot be read, tested or moved alone.
"""

import pytest
from source_scan import ROOT, TOP_PACKAGES, cycles, import_graph, python_files

#: The house limits.
MAX_MODULE_LINES = 500
MAX_PACKAGE_MODULES = 16


def test_the_library_has_no_import_cycle():
    assert cycles(import_graph(*TOP_PACKAGES)) == []


def test_the_cycle_finder_sees_a_function_level_cycle(tmp_path, monkeypatch):
    package = tmp_path / "optics" / "room"
    package.mkdir(parents=True)
    (package / "__init__.py").write_text("")
    (package / "a.py").write_text("from tiwfs.optics.room.b import thing\n")
    (package / "b.py").write_text("def thing():\n    from . import a\n")
    (package / "c.py").write_text("from tiwfs.optics.room import a\n")
    monkeypatch.setattr("source_scan.ROOT", tmp_path)
    assert cycles(import_graph("optics")) == [["tiwfs.optics.room.a", "tiwfs.optics.room.b"]]


def test_no_module_is_over_the_house_limit():
    long = {
        str(path.relative_to(ROOT)): n
        for path in python_files(*TOP_PACKAGES)
        if (n := len(path.read_text().splitlines())) > MAX_MODULE_LINES
    }
    assert long == {}


@pytest.mark.parametrize("top", TOP_PACKAGES)
def test_no_package_folder_holds_more_than_sixteen_modules(top):
    crowded = {}
    for init in (ROOT / top).rglob("__init__.py"):
        modules = [p for p in init.parent.glob("*.py") if p.name != "__init__.py"]
        if len(modules) > MAX_PACKAGE_MODULES:
            crowded[str(init.parent.relative_to(ROOT))] = len(modules)
    assert crowded == {}
