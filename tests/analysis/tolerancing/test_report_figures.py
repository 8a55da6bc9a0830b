"""The Monte Carlo figure of the tolerance report: one unit (nm), a title, the spec and the
budget level on both panels."""

import pytest

from tiwfs.analysis.tolerancing.run import _monte_carlo_figure, _sweep_section
from tiwfs.analysis.tolerancing.sweeps import Sweep, _plot


def test_the_monte_carlo_figure_has_a_title_one_unit_and_its_levels():
    values = [4e-9, 5e-9, 7e-9, 9e-9]
    stats = {"trials": 4, "spec": 6e-9, "cdf": {"value": values, "fraction": [0.25, 0.5, 0.75, 1]}}
    fig = _monte_carlo_figure(stats, "rms", budget_level=8e-9)
    assert "4 trials" in fig._suptitle.get_text()
    for ax in fig.axes:
        assert ax.get_xlabel() == "rms retrieval error [nm]"
        levels = sorted(line.get_xdata()[0] for line in ax.lines if line.get_linestyle() != "-")
        assert levels == pytest.approx([6.0, 8.0])  # the spec and the budget, in nm
    labels = [text.get_text() for text in fig.axes[1].get_legend().get_texts()]
    assert labels == ["spec 6 nm", "nominal + budget 8 nm"]


def test_without_a_budget_only_the_spec_is_drawn():
    stats = {"trials": 1, "spec": 6e-9, "cdf": {"value": [5e-9], "fraction": [1.0]}}
    fig = _monte_carlo_figure(stats, "ptv", budget_level=None)
    labels = [text.get_text() for text in fig.axes[1].get_legend().get_texts()]
    assert labels == ["spec 6 nm"]


def test_the_histogram_counts_trials_in_whole_ticks():
    # Few trials: matplotlib's default locator ticked 0.5, 1.5, ... trials (issue 24).
    values = [4e-9, 5e-9, 5.1e-9, 7e-9]
    stats = {"trials": 4, "spec": 6e-9, "cdf": {"value": values, "fraction": [0.25, 0.5, 0.75, 1]}}
    fig = _monte_carlo_figure(stats, "rms", budget_level=None)
    fig.canvas.draw()
    ticks = fig.axes[0].get_yticks()
    assert len(ticks) >= 2 and all(float(tick).is_integer() for tick in ticks)


def test_a_sweeps_finding_reads_as_a_sentence():
    sweep = Sweep("x", "A sweep", "x", [0.0, 1.0], {"error RMS [nm]": [1.0, 2.0]})
    sweep.finding = "visibility follows the law to within 0.01"
    section = _sweep_section(_plot(sweep, "error RMS [nm]"))
    assert section.text == "Visibility follows the law to within 0.01."
