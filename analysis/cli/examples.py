"""``tiwfs examples``: copy the shipped example files into a folder, laid out as in the
repository, so that the README's commands run from that folder on any machine."""

from __future__ import annotations

import argparse
from pathlib import Path

from tiwfs.analysis.cli.options import output_folder

#: The packages that ship examples, and the folder (relative to the repository root) each
#: one's ``examples/`` sits in; the copies keep these folders, so that relative paths between
#: the examples (a study's ``design = "../../configurations/examples/..."``) still resolve.
EXAMPLE_PACKAGES = {
    "tiwfs.configurations": "configurations",
    "tiwfs.optics.raytrace": "optics/raytrace",
    "tiwfs.analysis": "analysis",
}


def register(commands) -> None:
    """Add the command's parser to ``commands`` (an argparse sub-parsers action)."""
    examples = commands.add_parser(
        "examples",
        help="copy the shipped examples (designs, prescriptions, a study) into a folder",
        description="Copy the example TOML files installed with tiwfs into OUT, in the "
        "repository's folders (configurations/examples, optics/raytrace/examples, "
        "analysis/examples), so that the README's commands run from OUT.",
    )
    examples.add_argument(
        "--out", type=output_folder, default="tiwfs-examples", help="folder to copy into"
    )
    examples.add_argument("--list", action="store_true", help="list the examples, copy nothing")
    examples.set_defaults(run=run)


def shipped_examples() -> dict[str, bytes]:
    """Every installed example: its repository-relative path and its content."""
    from importlib.resources import files

    found = {}
    for package, folder in EXAMPLE_PACKAGES.items():
        for entry in sorted((files(package) / "examples").iterdir(), key=lambda e: e.name):
            if entry.name.endswith(".toml"):
                found[f"{folder}/examples/{entry.name}"] = entry.read_bytes()
    return found


def run(args: argparse.Namespace) -> int:
    """List or copy the examples; a different file already at a target is left untouched."""
    examples = shipped_examples()
    if args.list:
        print("\n".join(examples))
        return 0
    out = Path(args.out)
    clashes = [
        name
        for name in examples
        if (out / name).is_file() and (out / name).read_bytes() != examples[name]
    ]
    if clashes:
        raise ValueError(
            f"{out} already has different files at {', '.join(clashes)}: nothing was copied; "
            "choose another --out"
        )
    for name, content in examples.items():
        (out / name).parent.mkdir(parents=True, exist_ok=True)
        (out / name).write_bytes(content)
    print(f"copied {len(examples)} examples to {out}/; from there, for instance:")
    print(f"  cd {out} && tiwfs layout configurations/examples/fizeau_0p5m.toml")
    return 0
