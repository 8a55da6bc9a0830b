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
