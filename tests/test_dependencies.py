"""The dependency direction optics <- configurations <- analysis, and what the CLI loads.

``tiwfs.optics`` (the Fourier engine, the ray tracer) imports neither ``tiwfs.configurations``
nor ``tiwfs.analysis``; ``tiwfs.configurations`` (the layouts) never imports
``tiwfs.analysis``.  Every import statement counts, inside functions too.  And the command
line stays light: building its parser (``tiwfs --help``) and running ``tiwfs retrieve`` load
none of the 3-D, cluster and optimisation libraries, and building the parser loads not even
the numerical ones, checked in fresh interpreters.
"""

import json
import subprocess
import sys

import pytest
from source_scan import ROOT, imported_modules, module_name, python_files

from tiwfs.analysis.cli import main

#: What each layer may not import.
FORBIDDEN = {
    "optics": ("tiwfs.configurations", "tiwfs.analysis"),
    "configurations": ("tiwfs.analysis",),
}
#: Libraries the command line loads only for the commands that need them.
HEAVY = ("pyvista", "vtk", "vtkmodules", "dask", "distributed", "casadi")
#: Libraries only a command's ``run`` loads: building the parser (``tiwfs --help``) must not.
NUMERICAL = ("numpy", "scipy", "astropy")


def violations(layer: str) -> dict[str, list[str]]:
    """Files of ``layer`` importing what the layer may not, with the modules they import."""
    found = {}
    for path in python_files(layer):
        bad = [
            name
            for name in sorted(imported_modules(path))
            if any(name == f or name.startswith(f + ".") for f in FORBIDDEN[layer])
        ]
        if bad:
            found[str(path.relative_to(ROOT))] = bad
    return found


def test_the_scan_sees_function_level_and_relative_imports(tmp_path, monkeypatch):
    folder = tmp_path / "optics" / "sub"
    folder.mkdir(parents=True)
    source = folder / "sample.py"
    source.write_text(
        "import os\n"
        "def build():\n"
        "    from tiwfs.analysis.paper import cases\n"
        "    from ..frame import Frame\n"
        "    from . import plots\n"
    )
    monkeypatch.setattr("source_scan.ROOT", tmp_path)
    assert module_name(source) == "tiwfs.optics.sub.sample"
    assert imported_modules(source) == {
        "os",
        "tiwfs.analysis.paper",
        "tiwfs.optics.frame",
        "tiwfs.optics.sub",
        "tiwfs.optics.sub.plots",
    }


@pytest.mark.parametrize("layer", sorted(FORBIDDEN))
def test_dependencies_point_down(layer):
    assert violations(layer) == {}, f"{layer} must not import {FORBIDDEN[layer]}"


#: The rooms of ``tiwfs.optics`` and the rooms each may import: the dependency direction.
ROOM_IMPORTS = {
    "pupil": set(),
    "io": {"pupil"},
    "propagation": {"pupil", "io"},
    "retrieval": {"pupil", "io"},
    "sensors": {"pupil", "io", "propagation", "retrieval"},
    "evaluation": {"pupil", "io", "retrieval"},
    "raytrace": {"pupil", "io", "evaluation"},
}


def room_of(module: str) -> str | None:
    """The room of ``tiwfs.optics.<room>.<module>``; None for anything else."""
    parts = module.split(".")
    return parts[2] if parts[:2] == ["tiwfs", "optics"] and len(parts) > 2 else None


def test_every_room_is_listed():
    folders = {p.parent.name for p in (ROOT / "optics").glob("*/__init__.py")}
    assert folders == set(ROOM_IMPORTS)


def test_rooms_import_only_the_rooms_below_them():
    reached = {}
    for path in python_files("optics"):
        room = room_of(module_name(path))
        if room is None:
            continue
        bad = sorted(
            name
            for name in imported_modules(path)
            if room_of(name) not in (None, room, *ROOM_IMPORTS[room])
        )
        if bad:
            reached[str(path.relative_to(ROOT))] = bad
    assert reached == {}


#: The retrievers (ours, and the sensors compared with it), and the simulation side they must
#: never reach: retrieval sees frames only.
RETRIEVERS = [
    *sorted((ROOT / "optics" / "retrieval").glob("*.py")),
    *(
        ROOT / "optics" / "sensors" / f"{name}.py"
        for name in (
            "phase_retrieval",
            "shack_hartmann",
            "centroiding",
            "slope_reconstruction",
            "sensor_map",
            "shack_hartmann_retriever",
            "focal_plane_retriever",
        )
    ),
]
SIMULATION = (
    "tiwfs.optics.propagation",
    "tiwfs.optics.pupil.screens",
    "tiwfs.optics.evaluation",
)


def test_retrievers_import_nothing_of_the_simulation_or_the_truth():
    reached = {}
    for path in RETRIEVERS:
        bad = sorted(
            m
            for m in imported_modules(path)
            if any(m == s or m.startswith(s + ".") for s in SIMULATION)
        )
        if bad:
            reached[path.name] = bad
    assert reached == {}


def test_the_retriever_list_holds_the_retrieval_room():
    assert ROOT / "optics" / "retrieval" / "retriever.py" in RETRIEVERS
    assert len(RETRIEVERS) > 10


def loaded_after(code: str, libraries: tuple[str, ...] = HEAVY) -> list[str]:
    """Run ``code`` in a fresh interpreter; which of ``libraries`` it loaded."""
    report = (
        "import json, sys\n"
        f"{code}\n"
        "print(json.dumps(sorted({m.split('.')[0] for m in sys.modules} & set(LIBRARIES))))\n"
    )
    done = subprocess.run(
        [sys.executable, "-c", f"LIBRARIES = {list(libraries)!r}\n{report}"],
        capture_output=True,
        text=True,
        cwd=ROOT,
    )
    assert done.returncode == 0, done.stderr
    return json.loads(done.stdout.splitlines()[-1])


def test_building_the_parser_loads_nothing_heavy():
    assert loaded_after("import tiwfs.analysis.cli as cli\ncli.build_parser()") == []


def test_building_the_parser_loads_no_numerical_library():
    code = "import tiwfs.analysis.cli as cli\ncli.build_parser()"
    assert loaded_after(code, NUMERICAL) == []


def test_the_check_sees_a_numerical_library():
    assert loaded_after("import numpy", NUMERICAL) == ["numpy"]


def test_importing_a_package_loads_none_of_its_modules():
    code = (
        "import tiwfs.optics, tiwfs.configurations\n"
        "assert 'numpy' not in sys.modules, 'eager imports in a package __init__'"
    )
    assert loaded_after(code) == []


@pytest.fixture(scope="module")
def frame(tmp_path_factory):
    """A small noiseless frame (256 x 256, 40-pixel pupil) written by ``tiwfs simulate``."""
    path = tmp_path_factory.mktemp("frame") / "frame.fits"
    options = ["--n", "256", "--pupil-samples", "40", "--zernike", "4=0.05"]
    assert main(["simulate", "--out", str(path), *options]) == 0
    return path


@pytest.mark.parametrize("method", ["plain", "deconvolve"])
def test_retrieve_loads_nothing_heavy(frame, method):
    code = (
        "from tiwfs.analysis.cli import main\n"
        f"assert main(['retrieve', {str(frame)!r}, '--method', {method!r}, '--json']) == 0"
    )
    assert loaded_after(code) == []
