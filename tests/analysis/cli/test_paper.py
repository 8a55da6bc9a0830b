"""``tiwfs paper``: Table 1 of Henault 2005 as JSON and as text (four 1024 x 1024 cases each)."""

import json
import math
import re

from cli_helpers import rejected_by_argparse, run_json

from tiwfs.analysis.cli import main


def test_paper_json(tmp_path, capsys):
    # Runs the four cases of Table 1 at 1024 x 1024 (a few seconds).
    out = tmp_path / "paper"
    printed = run_json(capsys, ["paper", "--no-figures", "--out", str(out), "--json"])
    written = json.loads((out / "table1.json").read_text())
    assert printed == written
    assert [case["case"] for case in printed["cases"]] == [1, 2, 3, 4]
    for case in printed["cases"]:
        assert set(case["tiwfs"]) == set(case["paper"])
        assert all(math.isfinite(value) for value in case["tiwfs"].values())
    assert not list(out.glob("*.png"))


def test_paper_text_with_the_deconvolved_rows(tmp_path, capsys):
    out = tmp_path / "paper"
    capsys.readouterr()
    assert main(["paper", "--no-figures", "--out", str(out), "--method", "deconvolve"]) == 0
    text = capsys.readouterr().out
    lines = text.splitlines()
    assert lines[0].startswith("Henault 2005, Table 1: paper | tiwfs")
    assert lines[1].startswith("DECONVOLVED DIFF:")
    assert sum(line.startswith("DECONVOLVED DIFF") for line in lines) == 3  # caption + 2 rows
    assert lines[-1] == f"Wrote {out / 'table1.json'} (no figures asked for)"
    table = json.loads((out / "table1.json").read_text())
    assert all("tiwfs_deconvolved" in case for case in table["cases"])


def test_paper_text_with_every_methods_rows(tmp_path, capsys):
    out = tmp_path / "paper"
    capsys.readouterr()
    methods = ["plain", "deconvolve", "phase-shift", "phase-shift-deconvolve"]
    assert main(["paper", "--no-figures", "--out", str(out), "--method", *methods]) == 0
    lines = capsys.readouterr().out.splitlines()
    labels = ("DECONVOLVED DIFF", "PHASE-SHIFT DIFF", "PS+DECONV DIFF")
    assert [line.split(":")[0] for line in lines[1:4]] == list(labels)
    for label in labels:
        rows = [line for line in lines[4:] if line.startswith(label)]
        assert len(rows) == 2 and all(line.count(" - | ") == 4 for line in rows)
    table = json.loads((out / "table1.json").read_text())
    for case in table["cases"]:
        assert case["method"] == "plain"
        keys = ("tiwfs_deconvolved", "tiwfs_phase_shift", "tiwfs_phase_shift_deconvolved")
        for key, method in zip(keys, methods[1:], strict=True):
            assert set(case[key]) == {*case["paper"], "method", "fell_back"}
            # Table 1's noiseless frames: every method's own map, none fell back.
            assert case[key]["method"] == method and case[key]["fell_back"] is False


def test_paper_method_choices_are_the_four_retrieval_methods(capsys):
    error = rejected_by_argparse(capsys, ["paper", "--method", "wiener"])
    choices = re.findall(r"[\w-]+", error.split("choose from")[1].splitlines()[0])
    assert choices == ["plain", "deconvolve", "phase-shift", "phase-shift-deconvolve"]


def test_the_readme_paper_commands_write_to_distinct_folders():
    # Run in turn as written, none overwrites another's table1.json (issue 24).
    lines = [
        line.split("#")[0].split("tiwfs paper")[1].split()
        for line in open("README.md", encoding="utf-8").read().splitlines()
        if "tiwfs paper" in line and not line.lstrip().startswith(("`", "[", "-"))
    ]
    outs = [words[words.index("--out") + 1] if "--out" in words else "tiwfs-out" for words in lines]
    assert len(lines) >= 3 and len(set(outs)) == len(outs)
