"""The WFS-accuracy criterion: truth handling, visibility physics and input checks."""

from dataclasses import replace

import numpy as np
import pytest
from scipy.special import j1
from study_fixtures import FIZEAU, SMALL

from tiwfs.analysis.tolerancing.criterion import Evaluator, Settings
from tiwfs.configurations.design_file import load_design


@pytest.fixture(scope="module")
def layout():
    return load_design(FIZEAU)


def test_nominal_error_is_small_and_grows_with_a_misalignment(layout):
    evaluator = Evaluator(layout, SMALL)
    nominal = evaluator.evaluate(layout)
    assert nominal["rms"] < 632.8e-9 / 88  # better than the paper's plain-method accuracy
    assert nominal["visibility"] == pytest.approx(1.0, abs=1e-6)
    # An uncompensated decenter of the M2' section alone moves the reference image off the
    # main one.
    moved = evaluator.evaluate(layout.perturbed(ref_m2_decenter_y=20e-6))
    assert moved["rms"] > 3 * nominal["rms"]
    assert moved["visibility"] < 0.9


def test_a_common_m2_decenter_moves_both_images_when_the_sections_are_monolithic(layout):
    # M2' is part of M2: both images move, and the fringes stay far more visible than with
    # a separate M2' (measured: visibility 0.96 against 0.26, 6.7 nm against 29 nm).
    results = {}
    for monolithic in (True, False):
        design = replace(layout, monolithic=monolithic)
        results[monolithic] = Evaluator(design, SMALL).evaluate(
            design.perturbed(m2_decenter_y=20e-6)
        )
    assert results[True]["visibility"] > 0.9 > results[False]["visibility"]
    assert results[True]["rms"] < results[False]["rms"] / 2


def test_strehl_of_the_measured_aberration_follows_marechal(layout):
    sigma = 20e-9
    evaluator = Evaluator(layout, replace(SMALL, reference_aberration={7: sigma}))
    strehl = evaluator.evaluate(layout)["strehl"]
    assert strehl == pytest.approx(np.exp(-((2 * np.pi * sigma / 632.8e-9) ** 2)), rel=0.02)


def test_uniform_disk_source_visibility_follows_2_j1_x_over_x(layout):
    arms = layout.arms
    x = 1.6
    theta = x * arms.wavelength / (np.pi * arms.geometry.baseline)
    disk = replace(SMALL, source_diameter=theta, source_samples=6)
    visibility = Evaluator(layout, disk).evaluate(layout)["visibility"]
    assert visibility == pytest.approx(2 * j1(x) / x, abs=0.01)


def test_photon_noise_needs_a_generator_and_is_reproducible(layout):
    noisy = Evaluator(layout, replace(SMALL, photons=1e6))
    with pytest.raises(ValueError, match="needs a numpy Generator"):
        noisy.evaluate(layout)
    one = noisy.evaluate(layout, np.random.default_rng(5))
    two = noisy.evaluate(layout, np.random.default_rng(5))
    assert one == two
    assert one["rms"] > Evaluator(layout, SMALL).evaluate(layout)["rms"]


def test_several_noise_draws_of_one_layout_equal_separate_evaluations(layout):
    """evaluate_draws computes the noiseless image once for every draw: each draw's figures
    equal a fresh evaluator's for that draw alone, in any order, and the draws differ."""
    settings = replace(SMALL, photons=1e6)
    draws = Evaluator(layout, settings).evaluate_draws(
        layout, [np.random.default_rng(seed) for seed in (6, 5)]
    )
    alone = {
        s: Evaluator(layout, settings).evaluate(layout, np.random.default_rng(s)) for s in (5, 6)
    }
    assert draws == [alone[6], alone[5]]
    assert draws[0]["rms"] != draws[1]["rms"]
    with pytest.raises(ValueError, match="needs a numpy Generator"):
        Evaluator(layout, settings).evaluate_draws(layout, [np.random.default_rng(1), None])


@pytest.mark.parametrize(
    ("changes", "message"),
    [({"method": "magic"}, "method must be"), ({"photons": -1.0}, "photons must be > 0"),
     ({"bandwidth": -1e-9}, "bandwidth must be >= 0")],
)  # fmt: skip
def test_bad_settings_are_named(changes, message):
    with pytest.raises(ValueError, match=message):
        Settings(**changes)
