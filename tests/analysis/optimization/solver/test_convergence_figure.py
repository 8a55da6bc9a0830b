"""The optimisation report's convergence figure: a constraint-violation panel only where the
study has constraints (an unconstrained study's violation is IPOPT's zero, not a result)."""

import numpy as np

from tiwfs.analysis.optimization.solver.report import convergence_figure

HISTORY = {"objective": [1e-7, 8e-9, 6e-10], "violation": [0.0, 0.0, 0.0]}


def test_an_unconstrained_study_shows_the_objective_alone():
    figure = convergence_figure(HISTORY, "m", constrained=False)
    (axes,) = figure.axes
    assert axes.get_ylabel() == "objective [m]"
    np.testing.assert_allclose(axes.lines[0].get_ydata(), HISTORY["objective"])


def test_a_constrained_study_shows_the_violation_beside_the_objective():
    figure = convergence_figure({**HISTORY, "violation": [1e-2, 1e-5, 1e-9]}, "m")
    left, right = figure.axes
    assert left.get_ylabel() == "objective [m]"
    assert right.get_ylabel() == "constraint violation (relative)"
    np.testing.assert_allclose(right.lines[0].get_ydata(), [1e-2, 1e-5, 1e-9])


def test_separate_runs_are_separate_lines_from_their_own_iteration_zero_in_a_legend():
    """A reference-lens study's glass pairs: one line per pair, labelled, not joined."""
    runs = {
        "N-BK7 + F2": {"objective": [2e-7, 1e-8, 2e-9], "violation": [1.0, 1e-3, 1e-9]},
        "N-BK7 + N-SF11": {"objective": [3e-7, 1e-9], "violation": [1.0, 1e-8]},
    }
    figure = convergence_figure(runs["N-BK7 + N-SF11"], "m", runs=runs)
    for axes in figure.axes:
        assert [line.get_label() for line in axes.lines] == list(runs)
        assert [t.get_text() for t in axes.get_legend().get_texts()] == list(runs)
        for line, run in zip(axes.lines, runs.values(), strict=True):
            np.testing.assert_array_equal(line.get_xdata(), np.arange(len(run["objective"])))
    left, right = figure.axes
    np.testing.assert_allclose(left.lines[0].get_ydata(), runs["N-BK7 + F2"]["objective"])
    np.testing.assert_allclose(right.lines[1].get_ydata(), runs["N-BK7 + N-SF11"]["violation"])
