"""Issue 17: a study's memory is capped before any analysis runs (its other numbers are
checked by test_study.py::test_bad_study_files_name_the_key)."""

import pytest
from test_study import STUDY, write

from tiwfs.analysis.cli import main
from tiwfs.analysis.tolerancing.study import MAX_TRIAL_BYTES, frame_bytes, load_study
from tiwfs.optics.io.toml_input import InputError


def test_memory_cap_names_the_setting_to_lower(tmp_path):
    """n = 8192 with four phase steps: 16 B x 8192^2 x 4 arrays x 4 frames = 16 GiB."""
    assert frame_bytes(8192, 4) == 16 * 8192**2 * 16
    assert frame_bytes(8192, 4) > MAX_TRIAL_BYTES
    text = STUDY.replace("n = 256", 'n = 8192\nmethod = "phase-shift"')
    with pytest.raises(InputError, match=r"settings.n = 8192: .*16 GiB .*lower settings.n"):
        load_study(write(tmp_path, text))


def test_the_command_exits_2_with_one_line_before_any_analysis(tmp_path, capsys):
    study = write(tmp_path, STUDY.replace("trials = 6", "trials = 1e300"))
    assert main(["tolerance", str(study), "--out", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "trials = 1e+300: must be <= 1e+06" in err
    assert not (tmp_path / "out").exists()  # nothing ran
