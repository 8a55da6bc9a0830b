"""The criterion with phase shifting: a layout below B = 3R + r, which only phase-stepped
frames (the path actuator moved by each step) can measure, and the settings that choose it."""

import warnings
from dataclasses import replace

import numpy as np
import pytest
from study_fixtures import FIZEAU, SMALL

from tiwfs.analysis.tolerancing.criterion import FOUR_STEPS, Evaluator, Settings
from tiwfs.configurations.design_file import load_design

WAVELENGTH = 632.8e-9
# Every copy of a layout below 3R + r (perturbed, or its actuator stepped) says so.
pytestmark = pytest.mark.filterwarnings("ignore:baseline .* must exceed 3R:RuntimeWarning")


@pytest.fixture(scope="module")
def short():
    """The Fizeau design at B = 2R: R + r < B < 3R + r = 3.1 R."""
    layout = load_design(FIZEAU)
    return replace(
        layout,
        baseline=2 * layout.arms.geometry.pupil_radius,
        perturbation={},
        balance=None,
        allow_overlap=True,
        pointing=None,
        m2_section=None,
    )


def test_only_phase_shifting_measures_a_baseline_below_3r_plus_r(short):
    shifted = Evaluator(short, replace(SMALL, method="phase-shift"))
    assert shifted.retriever.method == "phase-shift"
    nominal = shifted.evaluate(short)
    # Measured: lambda/320, as good as the plain method at B = 4R (lambda/280).
    assert nominal["rms"] < WAVELENGTH / 200
    assert nominal["visibility"] == pytest.approx(1.0, abs=1e-6)
    with pytest.raises(ValueError, match="3R \\+ r"):
        Evaluator(short, SMALL)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", UserWarning)
        plain = Evaluator(short, replace(SMALL, allow_overlap=True)).evaluate(short)
    # The central term biases one frame's lobe: measured lambda/39.
    assert plain["rms"] > 5 * nominal["rms"]
    # A separate M2' decentred moves the reference image: the fringes fade (measured 0.29;
    # test_criterion.py finds 0.26 for one frame at B = 4R).
    moved = shifted.evaluate(short.perturbed(ref_m2_decenter_y=20e-6))
    assert moved["visibility"] < 0.5
    assert moved["rms"] > 3 * nominal["rms"]


def test_phase_shifting_with_the_deconvolution_evaluates(short):
    settings = replace(SMALL, method="phase-shift-deconvolve", phase_steps=(0.0, 2.1, 4.2))
    evaluator = Evaluator(short, settings)
    assert evaluator.retriever.source.steps.tolist() == [0.0, 2.1, 4.2]
    # Solving eq. 15 on the stepped lobe removes the rim error phase shifting alone keeps
    # (measured 0.15 against 1.49 nm RMS), though SMALL's reference arm carries 15 nm of Z5 and
    # Z8 that the model's flat reference disk leaves out; the guard keeps it, as recorded.
    result = evaluator.evaluate(short)
    alone = Evaluator(short, replace(settings, method="phase-shift")).evaluate(short)
    assert not result["fell_back"] and result["method"] == "phase-shift-deconvolve"
    assert np.isfinite(result["rms"]) and result["rms"] < alone["rms"] / 5
    assert result["visibility"] == pytest.approx(1.0, abs=1e-6)


def test_noisy_phase_stepped_frames_are_reproducible(short):
    # 1e6 photons: the noise (3.5 nm) dominates the noiseless error (1.5 nm) whatever the
    # draw; at 1e8 it is of the order of the draw-to-draw scatter and can lower it.
    noisy = Evaluator(short, replace(SMALL, method="phase-shift", photons=1e6))
    one = noisy.evaluate(short, np.random.default_rng(4))
    assert one == noisy.evaluate(short, np.random.default_rng(4))
    assert (
        one["rms"] > Evaluator(short, replace(SMALL, method="phase-shift")).evaluate(short)["rms"]
    )


@pytest.mark.parametrize(
    ("changes", "message"),
    [
        ({"method": "wiener"}, "method must be one of .*'phase-shift-deconvolve'"),
        ({"phase_steps": (0.0, 1.0)}, "at least 3 phase steps"),
        ({"phase_steps": (0.0, 0.0, 0.0)}, "degenerate"),
    ],
)
def test_bad_method_settings_are_named(changes, message):
    with pytest.raises(ValueError, match=message):
        Settings(**changes)


def test_the_default_steps_are_four_uniform_ones():
    assert Settings().phase_steps == FOUR_STEPS
    np.testing.assert_allclose(np.diff(FOUR_STEPS), np.pi / 2)
