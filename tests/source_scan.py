"""Reading the source tree for the packaging and dependency tests: files and their imports."""

import ast
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
#: The folders that install as ``tiwfs.<name>``.
TOP_PACKAGES = ("optics", "configurations", "analysis")


def python_files(*folders: str) -> list[Path]:
    """Every ``.py`` file under the given folders of the repository root."""
    return sorted(path for folder in folders for path in (ROOT / folder).rglob("*.py"))


def module_name(path: Path) -> str:
    """The dotted name a file imports as: ``optics/retrieval/unwrap.py`` is
    ``tiwfs.optics.retrieval.unwrap``."""
    parts = list(path.relative_to(ROOT).with_suffix("").parts)
    if parts[-1] == "__init__":
        parts.pop()
    return ".".join(["tiwfs", *parts] if parts[0] in TOP_PACKAGES else parts)


def imported_modules(path: Path) -> set[str]:
    """Every module an import statement of the file names, at any depth (inside functions
    too), relative imports resolved to absolute names."""
    package = module_name(path).split(".")
    if path.name != "__init__.py":
        package.pop()
    names = set()
    for node in ast.walk(ast.parse(path.read_text(), filename=str(path))):
        if isinstance(node, ast.Import):
            names.update(alias.name for alias in node.names)
        elif isinstance(node, ast.ImportFrom):
            base = package[: len(package) - node.level + 1] if node.level else []
            module = ".".join([*base, node.module] if node.module else base)
            names.add(module)
            # ``from package import name``: the name may be a module of that package.
            names.update(
                f"{module}.{alias.name}"
                for alias in node.names
                if not node.module or _is_module(f"{module}.{alias.name}")
            )
    return names


def _is_module(name: str) -> bool:
    """Whether a dotted ``tiwfs.*`` name is one of the repository's modules or packages."""
    parts = name.split(".")
    if len(parts) < 3 or parts[0] != "tiwfs" or parts[1] not in TOP_PACKAGES:
        return False
    path = ROOT.joinpath(*parts[1:])
    return path.with_suffix(".py").is_file() or (path / "__init__.py").is_file()


def import_graph(*folders: str) -> dict[str, set[str]]:
    """Module -> the repository modules it imports (any depth, relative imports resolved).

    A name that is not itself a module (``from tiwfs.optics.pupil.grid import PupilGrid`` also
    names ``...grid.PupilGrid``) counts as its longest prefix that is one; a package's own
    ``__init__`` imported by one of its modules is not an edge (importing a submodule always
    runs it).
    """
    modules = {module_name(path): path for path in python_files(*folders)}
    graph = {}
    for name, path in modules.items():
        edges = set()
        for imported in imported_modules(path):
            while imported and imported not in modules:
                imported = imported.rpartition(".")[0]
            if imported and imported != name and not name.startswith(imported + "."):
                edges.add(imported)
        graph[name] = edges
    return graph


def cycles(graph: dict[str, set[str]]) -> list[list[str]]:
    """The strongly connected components of more than one module (Tarjan), each sorted."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    found = []

    def visit(node: str) -> None:
        index[node] = low[node] = len(index)
        stack.append(node)
        for other in graph.get(node, ()):
            if other not in index:
                visit(other)
                low[node] = min(low[node], low[other])
            elif other in stack:
                low[node] = min(low[node], index[other])
        if low[node] == index[node]:
            component = []
            while True:
                member = stack.pop()
                component.append(member)
                if member == node:
                    break
            if len(component) > 1:
                found.append(sorted(component))

    for node in sorted(graph):
        if node not in index:
            visit(node)
    return sorted(found)
