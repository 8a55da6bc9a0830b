"""``tiwfs.analysis.optimization`` by study kind: imports run downward only, no cycle.

``solver/`` holds what every kind shares and imports no kind; each kind (``design/``,
``realign/``, ``sensor/``) imports ``solver/`` and its own modules, never another kind; and no
two modules import each other, directly or round a loop.  Every import statement counts,
inside functions too (:func:`source_scan.imported_modules`).  The house size rules hold too:
no module over 500 lines, no package folder with more than 16 modules of its own.
"""

from __future__ import annotations

from collections.abc import Mapping

import pytest
from source_scan import ROOT, imported_modules, module_name, python_files

PACKAGE = "tiwfs.analysis.optimization"
SHARED = "solver"
KINDS = ("design", "realign", "sensor")
MAX_LINES, MAX_MODULES = 500, 16


def import_graph() -> dict[str, set[str]]:
    """Each module of the package (not its ``__init__`` files) and the package's modules it
    imports (a ``from package import module`` counts as the module)."""
    paths = {module_name(p): p for p in python_files("analysis/optimization")}
    modules = {name for name, path in paths.items() if path.name != "__init__.py"}
    return {
        name: {target for target in imported_modules(paths[name]) if target in modules} - {name}
        for name in modules
    }


def cycles(graph: Mapping[str, set[str]]) -> list[list[str]]:
    """The strongly connected components of more than one node (Tarjan), each sorted."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    found = []

    def visit(node: str) -> None:
        index[node] = low[node] = len(index)
        stack.append(node)
        for target in graph.get(node, ()):
            if target not in index:
                visit(target)
                low[node] = min(low[node], low[target])
            elif target in stack:
                low[node] = min(low[node], index[target])
        if low[node] == index[node]:
            component = []
            while True:
                top = stack.pop()
                component.append(top)
                if top == node:
                    break
            if len(component) > 1:
                found.append(sorted(component))

    for node in sorted(graph):
        if node not in index:
            visit(node)
    return found


def room(module: str) -> str:
    """The subpackage a module of the package lives in (``kinds`` for the top-level one)."""
    return module.removeprefix(PACKAGE + ".").split(".")[0]


def test_the_cycle_finder_finds_a_loop_and_passes_a_chain():
    assert cycles({"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": {"a"}}) == [["a", "b", "c"]]
    assert cycles({"a": {"b"}, "b": {"c"}, "c": set()}) == []


def test_the_graph_holds_the_package_edges():
    # An empty graph would pass every test below: check two edges the code has.
    graph = import_graph()
    assert f"{PACKAGE}.solver.problem" in graph[f"{PACKAGE}.sensor.solve"]
    assert f"{PACKAGE}.design.solve" in graph[f"{PACKAGE}.design.layout"]


def test_no_import_cycle_in_the_optimization_package():
    assert cycles(import_graph()) == []


@pytest.mark.parametrize("kind", KINDS)
def test_a_kind_imports_only_the_shared_pieces_and_itself(kind):
    crossing = {
        module: sorted(t for t in targets if room(t) not in (kind, SHARED))
        for module, targets in import_graph().items()
        if room(module) == kind
    }
    assert {m: t for m, t in crossing.items() if t} == {}


def test_the_shared_pieces_and_the_kind_table_import_no_kind():
    upward = {
        module: sorted(t for t in targets if room(t) != SHARED)
        for module, targets in import_graph().items()
        if room(module) in (SHARED, "kinds")
    }
    assert {m: t for m, t in upward.items() if t} == {}


def test_the_kind_table_names_modules_with_a_run_study():
    import importlib

    from tiwfs.analysis.optimization.kinds import KIND_MODULES

    assert set(KIND_MODULES) == set(KINDS)
    for kind, module in KIND_MODULES.items():
        assert room(f"{PACKAGE}.{module}") == kind
        assert callable(importlib.import_module(f"{PACKAGE}.{module}").run_study)


def test_modules_and_folders_keep_the_house_sizes():
    folder = ROOT / "analysis" / "optimization"
    long = {
        str(p.relative_to(ROOT)): n
        for p in folder.rglob("*.py")
        if (n := len(p.read_text().splitlines())) > MAX_LINES
    }
    crowded = {
        str(d.relative_to(ROOT)): n
        for d in [folder, *(p.parent for p in folder.rglob("*/__init__.py"))]
        if (n := len([p for p in d.glob("*.py") if p.name != "__init__.py"])) > MAX_MODULES
    }
    assert long == {} and crowded == {}
