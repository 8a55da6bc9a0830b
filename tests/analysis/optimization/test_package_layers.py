"""``tiwfs.analysis.optimization`` by study kind: imports run downward only, no cycle.

``solver/`` holds what every kind shares and imports no kind; each kind (``design/``,
``realign/``, ``sensor/``) imports ``solver/`` and its own modules, never another kind; and no
two modules import each other, directly or round a loop.  Every import statement counts,
inside functions too (:func:`source_scan.imported_modules`).  The whole library's cycles and
the house size rules are tests/test_architecture.py's.
"""

from __future__ import annotations

import pytest
from source_scan import ROOT, cycles
from source_scan import import_graph as library_graph

PACKAGE = "tiwfs.analysis.optimization"
SHARED = "solver"
KINDS = ("design", "realign", "sensor")


def import_graph() -> dict[str, set[str]]:
    """Each module of the package (not its ``__init__`` files) and the package's modules it
    imports (a ``from package import module`` counts as the module)."""
    graph = library_graph("analysis/optimization")
    return {
        name: {t for t in targets if t in graph and not t.endswith(".__init__")}
        for name, targets in graph.items()
        if ROOT.joinpath(*name.split(".")[1:]).with_suffix(".py").is_file()
    }


def room(module: str) -> str:
    """The subpackage a module of the package lives in (``kinds`` for the top-level one)."""
    return module.removeprefix(PACKAGE + ".").split(".")[0]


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
