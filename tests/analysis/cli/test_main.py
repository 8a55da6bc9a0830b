"""The ``tiwfs`` entry point: the parser of every command, ``--version``, exit statuses."""

import argparse
import importlib
import importlib.metadata

import pytest

from tiwfs.analysis.cli import COMMANDS, build_parser, main, trade


def test_every_command_module_registers_its_parser_and_run():
    subparsers = next(
        action
        for action in build_parser()._actions
        if isinstance(action, argparse._SubParsersAction)
    )
    names = [name.replace("_", "-") for name in COMMANDS]
    assert list(subparsers.choices) == names  # the order --help lists
    for name, module in zip(names, COMMANDS, strict=True):
        command = subparsers.choices[name]
        assert (
            command.get_default("run")
            is importlib.import_module(f"tiwfs.analysis.cli.{module}").run
        )


def test_version_is_the_installed_distributions(capsys):
    with pytest.raises(SystemExit) as exit_:
        main(["--version"])
    assert exit_.value.code == 0
    assert capsys.readouterr().out == f"tiwfs {importlib.metadata.version('tiwfs')}\n"


def test_a_command_is_required(capsys):
    with pytest.raises(SystemExit) as exit_:
        main([])
    assert exit_.value.code == 2
    assert "required" in capsys.readouterr().err


@pytest.mark.parametrize(
    ("error", "status", "message"),
    [
        (ValueError("bad value"), 2, "tiwfs trade: error: bad value"),
        (FileNotFoundError("no such file"), 2, "tiwfs trade: error: no such file"),
        (KeyboardInterrupt(), 130, "tiwfs trade: interrupted; finished trials are kept"),
    ],
)
def test_errors_become_an_exit_status_and_one_line(monkeypatch, capsys, error, status, message):
    def raising(args):
        raise error

    monkeypatch.setattr(trade, "run", raising)
    capsys.readouterr()
    assert main(["trade", "design.toml", "--out", "unused"]) == status
    assert capsys.readouterr().err.startswith(message)


def test_a_library_warning_reads_as_one_line_naming_the_command(tmp_path, capsys):
    from tiwfs.analysis.cli import main

    out = tmp_path / "f.fits"
    argv = ["simulate", "--out", str(out), "--n", "256", "--pupil-samples", "40"]
    assert main([*argv, "--baseline", "0.5", "--allow-overlap"]) == 0
    err = capsys.readouterr().err
    assert err.startswith("tiwfs simulate: warning: baseline B = 0.5 m <= 3R + r")
    assert ".py:" not in err and "UserWarning" not in err


def test_a_warning_over_several_lines_is_printed_on_one():
    import io

    from tiwfs.analysis.cli import _command_warning

    # astropy's header warnings span three lines (found by tests/fuzz/run_fuzz.py).
    out = io.StringIO()
    message = "Error validating header\n    cannot fit 'int'\nThere may be extra bytes"
    _command_warning("retrieve")(UserWarning(message), UserWarning, "x.py", 1, file=out)
    expected = "tiwfs retrieve: warning: Error validating header cannot fit 'int' There may be"
    assert out.getvalue().startswith(expected) and out.getvalue().count("\n") == 1
