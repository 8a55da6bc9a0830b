"""A shipped input file given to a command that reads another kind is named for what it is
and the command that reads it, not as a file missing that command's first required key."""

import glob

import pytest
from cli_helpers import fails

from tiwfs.analysis.cli.file_kinds import KINDS, check_kind

#: Every shipped example, by the kind its own command reads.
EXAMPLES = {
    "layout design": glob.glob("configurations/examples/*.toml"),
    "ray-trace prescription": glob.glob("optics/raytrace/examples/*.toml"),
    "tolerance study": ["analysis/examples/fizeau_tolerances.toml"],
    "optimization study": glob.glob("analysis/examples/optimize_*.toml"),
}
CASES = [(kind, path) for kind, paths in EXAMPLES.items() for path in paths]


def test_every_shipped_toml_example_has_a_kind():
    shipped = set(glob.glob("*/examples/*.toml") + glob.glob("*/*/examples/*.toml"))
    assert shipped == {path for _, path in CASES}


@pytest.mark.parametrize(("kind", "path"), CASES)
def test_each_example_is_its_own_kind_and_no_other(kind, path):
    check_kind(path, kind)  # its own command reads it
    for other in set(KINDS) - {kind}:
        with pytest.raises(ValueError) as caught:
            check_kind(path, other)
        assert str(caught.value).startswith(f"{path} is a")
        assert f" {kind} (read by {KINDS[kind][1]}), not a" in str(caught.value)


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (
            ["optimize", "analysis/examples/fizeau_tolerances.toml", "--out", "{out}"],
            "is a tolerance study (read by tiwfs tolerance), not an optimization study",
        ),
        (
            ["trace", "configurations/examples/fizeau_0p5m.toml"],
            "is a layout design (read by tiwfs simulate, layout and trade), not a ray-trace",
        ),
    ],
)
def test_the_wrong_command_names_the_files_kind_and_its_command(tmp_path, capsys, argv, message):
    argv = [arg.replace("{out}", str(tmp_path / "out")) for arg in argv]
    err = fails(capsys, argv)
    assert message in err and "missing required key" not in err
    assert not (tmp_path / "out").exists()


def test_a_file_of_no_known_kind_is_left_to_its_loader(tmp_path):
    path = tmp_path / "notes.toml"
    path.write_text('title = "notes"\n')
    check_kind(path, "layout design")
    path.write_text("not = [toml\n")
    check_kind(path, "layout design")
