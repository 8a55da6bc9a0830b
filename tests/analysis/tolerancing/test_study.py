"""Study files and ``tiwfs tolerance``: bad keys named, a full run, kill-safe resume."""

import json
import re
import textwrap

import pytest

from tiwfs.analysis.cli import main
from tiwfs.analysis.tolerancing.criterion import FOUR_STEPS
from tiwfs.analysis.tolerancing.study import load_study
from tiwfs.optics.io.toml_input import InputError

STUDY = """
name = "small"
design = "{design}"
seed = 2
trials = 6
criterion = "rms"
spec = "3 nm"
budget = "1 nm"
compensators = ["focus", "pointing", "delay"]
analyses = ["sensitivity", "monte_carlo", "source_size"]

[settings]
n = 256
pupil_samples = 40

[reference_aberration]
5 = "15 nm"

[[tolerance]]
name = "m2_decenter_x"
value = "4 um"
distribution = "normal"

[[tolerance]]
name = "m2_tilt_x"
value = "4 arcsec"
distribution = "uniform"
"""


def write(tmp_path, text=STUDY):
    design = tmp_path / "design.toml"
    design.write_text(open("configurations/examples/fizeau_0p5m.toml").read())
    path = tmp_path / "study.toml"
    path.write_text(textwrap.dedent(text).replace("{design}", "design.toml"))
    return path


#: Issue 17: an edited line (its key's line in STUDY) and the start of its error message:
#: finite, whole, capped, with units and within bounds.
LIMITS = {
    "seed = inf": "seed = inf: must be a finite number",
    "seed = 1.5": "seed = 1.5: expected a whole number",
    "trials = inf": "trials = inf: must be a finite number",
    "trials = nan": "trials = nan: must be a finite number",
    "trials = 1e300": "trials = 1e\\+300: must be <= 1e\\+06",
    "n = inf": "settings.n = inf: must be a finite number",
    "n = 128.5": "settings.n = 128.5: expected a whole number",
    "n = 1e9": "settings.n = 1000000000.0: must be <= 8192",
    "pupil_samples = inf": "pupil_samples = inf: must be a finite",
    "pupil_samples = 200": "pupil_samples = 200: must be <= 128",
    'spec = "-6 nm"': "spec = '-6 nm': must be > 0 m",
    "spec = nan": "spec = nan: must be a finite number",
    "spec = 3": "spec = 3: a value in m needs its unit",
    'pupil_samples = 40\nbandwidth = "2 um"': "settings.bandwidth = '2 um': must be <= 6.328e-07 m",
    "5 = nan": "reference_aberration.5 = nan: must be a finite",
    'value = "nan um"': "tolerance\\[1\\].value = 'nan um': must be a",
}


def _line(new: str) -> str:
    """The line of STUDY that ``new`` edits: the first one with the same key."""
    key = new.split(" =")[0]
    return next(line for line in STUDY.splitlines() if line.startswith(f"{key} = "))


@pytest.mark.parametrize(
    ("old", "new", "message"),
    [
        ('name = "m2_tilt_x"', 'name = "m3_tilt"', r"tolerance\[2\].name = 'm3_tilt'.*unknown"),
        ('value = "4 arcsec"\n', "", r"tolerance\[2\].*uniform distribution needs its width"),
        ("trials = 6", "trials = 0", "trials = 0: must be >= 1"),
        ('design = "{design}"', 'design = "missing.toml"', "design = 'missing.toml': no such"),
        ('design = "{design}"\n', "", "missing required key design"),
        ('criterion = "rms"', 'criterion = "peak"', "criterion = 'peak': expected one of"),
        ('"source_size"]', '"source_size", "wind"]', "unknown analysis 'wind'"),
        ("n = 256", "n = 256\nbogus = 1", r"settings.bogus = 1: unknown key"),
        # Issue 17: the same key given another value (LIMITS), and these.
        ('name = "m2_tilt_x"', 'name = "m2_decenter_x"',
         "tolerance\\[2\\].name = 'm2_decenter_x': this tolerance is already given"),
        *((_line(new), new, message) for new, message in LIMITS.items()),
    ],
)  # fmt: skip
def test_bad_study_files_name_the_key(tmp_path, old, new, message):
    assert old in STUDY
    with pytest.raises(InputError, match=message) as caught:
        load_study(write(tmp_path, STUDY.replace(old, new, 1)))
    assert str(caught.value).startswith(str(tmp_path / "study.toml"))


def test_tolerance_command_writes_the_report_and_resumes(tmp_path, capsys):
    path = write(tmp_path)
    out = tmp_path / "out"
    assert main(["tolerance", str(path), "--out", str(out), "--scheduler", "serial",
                 "--quiet"]) == 0  # fmt: skip
    assert "Monte Carlo: 6 trials" in capsys.readouterr().out
    assert not (out / ".tiwfs.lock").exists()  # a finished run leaves no lock file
    html = (out / "report.html").read_text()
    for heading in ("Sensitivity", "Monte Carlo", "Fringe visibility against source size",
                    "m2_decenter_x", "seed"):  # fmt: skip
        assert heading in html
    # Each tolerance in its own unit (4 um, 4 arcsec), not a column headed "[SI]".
    assert "[SI]" not in html
    assert re.search(r"m2_tilt_x</td>\s*<td[^>]*>4\.0+</td>\s*<td[^>]*>arcsec</td>", html)
    assert re.search(r"m2_decenter_x</td>\s*<td[^>]*>4\.0+</td>\s*<td[^>]*>µm</td>", html)
    results = json.loads((out / "results.json").read_text())
    trials = results["results"]["monte_carlo"]["trials"]
    assert [t["index"] for t in trials] == list(range(6))
    # Without --resume a second run refuses the filled store; with it, nothing is re-run.
    assert main(["tolerance", str(path), "--out", str(out), "--scheduler", "serial",
                 "--quiet"]) == 2  # fmt: skip
    err = capsys.readouterr().err
    # The command's option, not the library's keyword.
    assert "pass --resume to run only the missing ones" in err and "resume=True" not in err
    assert main(["tolerance", str(path), "--out", str(out), "--scheduler", "serial",
                 "--quiet", "--resume"]) == 0  # fmt: skip
    # Every trial came from the store: no throughput to state (it printed nan).
    printed = capsys.readouterr().out
    assert "Monte Carlo: 6 trials" in printed and "(none run, 6 from the store)" in printed
    assert "nan" not in printed
    again = json.loads((out / "results.json").read_text())
    assert again["results"]["monte_carlo"]["trials"] == trials
    # The sweep's points are trials of the runner too: stored, the same after the resume.
    assert (out / "sweeps" / "source_size-1.sqlite").exists()
    assert again["results"]["sweeps"] == results["results"]["sweeps"]
    statistics = again["results"]["monte_carlo"]["statistics"]
    assert (statistics["trials_run"], statistics["trials_resumed"]) == (0, 6)
    assert statistics["trials_per_second"] is None
    html = (out / "report.html").read_text()
    assert "throughput of this run" not in html and not re.search(r"\bnan\b", html)
    assert "trials resumed from the store" in html


def failing_trials(monkeypatch, streams):
    """Make the Monte Carlo trials of the given noise streams (trial index + 1) raise, as a
    trial whose beam is lost would; every other evaluation runs as usual."""
    from tiwfs.analysis.tolerancing import analyses

    original = analyses.evaluate

    def evaluate(study, perturbation, stream=0):
        if stream in streams:
            raise RuntimeError("every ray of the main arm is vignetted")
        return original(study, perturbation, stream)

    monkeypatch.setattr(analyses, "evaluate", evaluate)


def test_a_failed_trial_is_recorded_and_the_study_goes_on(tmp_path, capsys, monkeypatch):
    path, out = write(tmp_path), tmp_path / "out"
    failing_trials(monkeypatch, {3})  # trial 2
    command = ["tolerance", str(path), "--out", str(out), "--scheduler", "serial", "--quiet"]
    assert main(command) == 1  # the report is written, but a trial failed
    captured = capsys.readouterr()
    assert "Traceback" not in captured.err
    assert (
        "1 Monte Carlo trial failed (indices 2; trial 2: RuntimeError: every ray of the main "
        "arm is vignetted)" in captured.err
    )
    assert "rerun with --resume" in captured.err and "resume=True" not in captured.err
    assert "Monte Carlo: 5 trials" in captured.out
    results = json.loads((out / "results.json").read_text())["results"]["monte_carlo"]
    assert [t["index"] for t in results["trials"]] == [0, 1, 3, 4, 5]
    error = "RuntimeError: every ray of the main arm is vignetted"
    assert results["failed"] == [{"index": 2, "error": error}]
    statistics = results["statistics"]
    assert statistics["trials"] == 5 and statistics["trials_failed"] == 1
    assert (statistics["trials_run"], statistics["trials_resumed"]) == (6, 0)
    html = (out / "report.html").read_text()
    assert "Failed trials" in html and error in html and "trials failed (left out)" in html
    # The study went on: the sweep after the Monte Carlo is in the report; no lock is left.
    assert "Fringe visibility against source size" in html
    assert not (out / ".tiwfs.lock").exists()
    # The cause fixed, --resume runs the failed trial alone and the study is whole.
    monkeypatch.undo()
    assert main([*command, "--resume"]) == 0
    assert "Monte Carlo: 6 trials" in capsys.readouterr().out
    results = json.loads((out / "results.json").read_text())["results"]["monte_carlo"]
    assert [t["index"] for t in results["trials"]] == list(range(6)) and not results["failed"]
    assert (results["statistics"]["trials_run"], results["statistics"]["trials_resumed"]) == (1, 5)


def test_a_study_whose_every_trial_fails_still_reports(tmp_path, capsys, monkeypatch):
    path, out = write(tmp_path), tmp_path / "out"
    failing_trials(monkeypatch, set(range(1, 7)))
    assert main(["tolerance", str(path), "--out", str(out), "--scheduler", "serial",
                 "--quiet"]) == 1  # fmt: skip
    captured = capsys.readouterr()
    assert "Traceback" not in captured.err and "6 Monte Carlo trials failed (indices 0-5" in (
        captured.err
    )
    assert "Monte Carlo: 0 trials (6 run)" in captured.out
    html = (out / "report.html").read_text()
    assert "No trial finished: all 6 failed" in html and "Sensitivity" in html


def test_shipped_example_study_loads():
    study = load_study("analysis/examples/fizeau_tolerances.toml")
    assert study.study.trials == 100 and "monte_carlo" in study.analyses


def test_settings_choose_any_retrieval_method_and_the_phase_steps(tmp_path):
    stepped = 'pupil_samples = 40\nmethod = "phase-shift-deconvolve"\nphase_steps = [0, 2.1, 4.2]'
    study = load_study(write(tmp_path, STUDY.replace("pupil_samples = 40", stepped))).study
    assert study.settings.method == "phase-shift-deconvolve"
    assert study.settings.phase_steps == (0.0, 2.1, 4.2)
    default = 'pupil_samples = 40\nmethod = "phase-shift"'
    study = load_study(write(tmp_path, STUDY.replace("pupil_samples = 40", default))).study
    assert study.settings.phase_steps == FOUR_STEPS


@pytest.mark.parametrize(
    ("new", "message"),
    [
        ('method = "wiener"', r"settings.method = 'wiener': expected one of 'plain', 'deconv"),
        ('method = "phase-shift"\nphase_steps = [0, 0, 0]', r"phase_steps = \[0, 0, 0\]: .*rank"),
        ('method = "phase-shift"\nphase_steps = [0, 1]', r"phase_steps = \[0, 1\]: .*at least 3"),
        ('method = "phase-shift"\nphase_steps = "90 deg"', "expected a list of phase steps in rad"),
        ("phase_steps = [0, 2.1, 4.2]", "phase_steps = .*only the phase-shift methods"),
    ],
)
def test_bad_method_settings_name_the_key(tmp_path, new, message):
    text = STUDY.replace("pupil_samples = 40", f"pupil_samples = 40\n{new}")
    with pytest.raises(InputError, match=message):
        load_study(write(tmp_path, text))
