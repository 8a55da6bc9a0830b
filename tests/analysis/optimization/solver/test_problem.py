"""The problem API: layout degrees of freedom as variables, IPOPT against analytic optima."""

import casadi
import numpy as np
import pytest
from disc_problem import disc_projection_problem

from tiwfs.analysis.optimization.solver.models import layout_arm, prescription_arm
from tiwfs.analysis.optimization.solver.problem import DesignProblem, Variable
from tiwfs.configurations.design_file import load_design
from tiwfs.configurations.layout import arm_statistics
from tiwfs.optics.raytrace.files.prescription import load_prescription
from tiwfs.optics.raytrace.materials import glass

M2 = ["m2_decenter_x", "m2_decenter_y", "m2_tilt_x", "m2_tilt_y", "m2_despace"]


def test_fizeau_main_arm_zernike_terms_of_m2_motions_equal_the_layout_trace():
    layout = load_design("configurations/examples/fizeau_0p5m.toml")
    arm = layout_arm(layout, "main", M2, n=20)
    motion = [1e-5, -2e-5, 1e-5, 2e-5, 5e-6]
    terms = np.array(arm.zernike_function(range(1, 12))(motion)).ravel()
    moved = layout.perturbed(**dict(zip(M2, motion, strict=True)))
    truth = arm_statistics(
        moved.arms.main_map, moved.arms.geometry.pupil_radius, moved.wavelength, 11, 20
    )
    expected = [truth["zernike"][str(j)] for j in range(1, 12)]
    assert np.abs(expected).max() > 1e-8  # tens of nm of coma and astigmatism
    np.testing.assert_allclose(terms, expected, rtol=0, atol=1e-14)


def test_reference_arm_variables_that_move_the_main_arm_are_refused():
    layout = load_design("configurations/examples/fizeau_0p5m.toml")
    with pytest.raises(ValueError, match="move the main arm"):
        layout_arm(layout, "reference", ["m2_despace"])
    with pytest.raises(ValueError, match="unknown degree"):
        layout_arm(layout, "main", ["m3_tilt"])


def plano_convex_problem() -> DesignProblem:
    """The singlet's front curvature and back distance for an EFL of 0.12 m at 587.6 nm,
    minimising the RMS WFE on axis."""
    system = load_prescription("optics/raytrace/examples/singlet.toml")
    arm = prescription_arm(
        system, {"c1": (0, "curvature"), "back": (1, "thickness")}, n=16, fields=[(0.0, 0.0)]
    )
    problem = DesignProblem(
        [
            Variable("c1", arm.initial[0], 5.0, 40.0, "1/m"),
            Variable("back", arm.initial[1], 0.05, 0.15, "m"),
        ]
    )
    rms = arm.rms(problem.p)
    problem.minimize(casadi.sqrt(casadi.sum2(rms * rms) / rms.shape[1]), "rms_wfe", "m")
    problem.constrain("efl", arm.first_order(problem.p, 587.6e-9).efl, "==", 0.12)
    return problem


def test_ipopt_finds_the_plano_convex_curvature_of_a_given_focal_length():
    # A plano-convex lens has EFL = R / (n - 1) whatever its thickness: the EFL constraint
    # alone fixes the front curvature; the back distance then minimises the RMS WFE.
    wavelength = 587.6e-9
    outcome = plano_convex_problem().solve()
    assert outcome.solved, outcome.solver_status
    n = float(glass("N-BK7").index(wavelength))
    assert outcome.variables["c1"]["final"] == pytest.approx(1 / ((n - 1) * 0.12), rel=1e-9)
    assert outcome.constraints["efl"]["satisfied"]


def test_bad_variables_are_named():
    with pytest.raises(ValueError, match="variable r1: lower bound 2 must be below"):
        Variable("r1", 1.0, 2.0, 0.5, "m")
    with pytest.raises(ValueError, match="variable r1: initial value 3 lies outside"):
        Variable("r1", 3.0, 0.0, 1.0, "m")
    problem = DesignProblem([Variable("r1", 0.5, 0.0, 1.0, "m")])
    with pytest.raises(ValueError, match="kind must be one of"):
        problem.constrain("efl", problem.p[0], "<", 1.0)


def test_slsqp_with_the_exact_gradients_reaches_the_analytic_optimum_too():
    """The plano-convex problem by scipy's SLSQP given casadi's exact gradients: the same
    analytic curvature; its gradients equal central differences of the compiled values."""
    problem = plano_convex_problem()
    wavelength = 587.6e-9
    trace = []
    result = problem.solve_scipy(exact=True, trace=trace)
    n = float(glass("N-BK7").index(wavelength))
    assert result["variables"]["c1"]["final"] == pytest.approx(1 / ((n - 1) * 0.12), rel=1e-6)
    assert len(trace) == result["iterations"] and trace[-1][0] <= result["seconds"]
    # The derivatives scipy is given equal central differences of the program's values.
    nlp = problem.program()[0]
    functions = nlp.functions()
    y = np.array([0.1, -0.2])
    for value, derivative in (("f", "grad_f"), ("g", "jac_g")):
        exact = functions[derivative](y).ravel()
        for k in range(2):
            h = np.zeros(2)
            h[k] = 1e-6
            numeric = (functions[value](y + h) - functions[value](y - h)).ravel()[0] / 2e-6
            assert exact[k] == pytest.approx(numeric, rel=1e-5, abs=1e-12)
    with pytest.raises(ValueError, match="give no numeric"):
        problem.solve_scipy(exact=True, numeric={"objective": lambda p: 0.0})


def nearest_point_problem(kind: str) -> DesignProblem:
    """The point of ``x + y kind 1`` nearest to (1, 2), as a least-squares objective: the
    residuals ``(x - 1, y - 2)``.  Analytic optimum: the projection (0, 1)."""
    problem = DesignProblem([Variable("x", 0.5, -3.0, 3.0), Variable("y", 0.5, -3.0, 3.0)])
    x, y = problem.p[0], problem.p[1]
    problem.minimize_rms(casadi.vertcat(x - 1, y - 2))
    problem.constrain("sum", x + y, kind, 1.0)
    return problem


@pytest.mark.parametrize("kind", ["==", "<="])
def test_the_gauss_newton_sqp_reaches_the_analytic_projection(kind):
    """The Gauss-Newton SQP and IPOPT on the same program: the projection of (1, 2) on
    ``x + y = 1`` (active as an inequality too), residuals (-1, -1), RMS 1; the SQP records its
    iterates' history as IPOPT does."""
    for method in ("sqp", "ipopt"):
        outcome = nearest_point_problem(kind).solve(method=method)
        assert outcome.solved, (method, outcome.solver_status)
        assert outcome.variables["x"]["final"] == pytest.approx(0.0, abs=1e-6)
        assert outcome.variables["y"]["final"] == pytest.approx(1.0, abs=1e-6)
        assert outcome.objective_final == pytest.approx(1.0, rel=1e-7)  # the 1e-8 margin
        history = outcome.extra["history"]["objective"]
        assert len(history) >= 2 and history[-1] == pytest.approx(outcome.objective_final)
    # An inequality is held inside its bound (by 1e-8 of it): a re-trace of the written
    # design must not read a hair beyond a bound an SQP lands on.
    outcome = nearest_point_problem("<=").solve(method="sqp")
    assert outcome.constraints["sum"]["value"] < 1.0


def test_an_sqp_stalled_at_the_analytic_optimum_is_solved_to_the_acceptable_level():
    """A tolerance no iterate meets (1e-16) and a floor on the step (1e-5, through the
    plugin options) that a step near the optimum falls below: the SQP stops stalled at the
    projection on the circle (on this problem, quadratic in both its residuals and its row,
    it otherwise reaches a stationarity of exactly 0).  That is an optimum, and the
    outcome says so: solved, with the first-order test it passed and the KKT residuals it
    reached."""
    problem = disc_projection_problem()
    problem.plugin_options = {"min_step_size": 1e-5}
    outcome = problem.solve(method="sqp", tolerance=1e-16)
    assert outcome.solved, outcome.solver_status
    assert outcome.solver_status.startswith("solved to the acceptable level: search direction")
    inside = np.sqrt(1 - 1e-8)  # the row held INSIDE its bound
    for name, truth in (("x", 1 / np.sqrt(5)), ("y", 2 / np.sqrt(5))):
        assert outcome.variables[name]["final"] == pytest.approx(truth * inside, abs=1e-8)
    first_order = outcome.extra["first_order"]
    assert first_order["passed"]
    assert first_order["stop"] == "search direction too small (stalled)"
    assert 0 <= first_order["stationarity"] <= first_order["level"] == 1e-6
    assert "stationarity" in first_order["test"]


def test_the_sqp_converges_fast_along_a_curved_active_constraint():
    """The rows' curvature is in the SQP's Hessian: on the circle (an active curved row) it
    converges in a few iterations, as IPOPT does, not linearly (without the curvature it
    took 82 iterations at tolerance 1e-8), to the analytic (1, 2) / sqrt(5)."""
    for method in ("sqp", "ipopt"):
        outcome = disc_projection_problem().solve(method=method, tolerance=1e-10)
        assert outcome.solver_status == "solved", (method, outcome.solver_status)
        assert outcome.iterations <= 10, (method, outcome.iterations)
        assert outcome.variables["x"]["final"] == pytest.approx(1 / np.sqrt(5), abs=1e-8)


def test_an_iteration_limit_is_a_failure_for_both_solvers_the_sqps_naming_its_residuals():
    """Stopped by its iteration limit before the tolerance, neither solver counts the
    iterate solved (the same study's exit status must not depend on the solver); the SQP's
    status names the stop and the KKT residuals it had reached."""
    for method in ("sqp", "ipopt"):
        outcome = disc_projection_problem().solve(method=method, max_iterations=2)
        assert not outcome.solved, method
        assert outcome.solver_status.startswith("iteration limit reached before convergence")
    outcome_sqp = disc_projection_problem().solve(method="sqp", max_iterations=2)
    first_order = outcome_sqp.extra["first_order"]
    assert not first_order["passed"] and first_order["level"] is None
    assert first_order["stop"] == "iteration limit reached before convergence"
    for residual in ("stationarity", "complementarity", "primal violation"):
        assert residual in outcome_sqp.solver_status


def test_the_outcome_records_which_solver_ran_and_the_inward_hold_of_inequalities():
    """``extra["solver"]`` (hence results.json) names the method, its Hessian, tolerance and
    iteration limit as given, and the 1e-8 inward hold of inequality rows; the summary line
    names the solver."""
    sqp = disc_projection_problem().solve(method="sqp", tolerance=1e-9, max_iterations=40)
    record = sqp.to_json()["solver"]
    assert record["method"] == "sqp" and record["name"].startswith("Gauss-Newton SQP")
    assert record["tolerance"] == 1e-9 and record["max_iterations"] == 40
    assert "curvature, by central differences" in record["hessian"]
    assert record["inequality_inside"] == 1e-8
    assert "(solver: Gauss-Newton SQP, QPs by qpOASES)" in sqp.summary_lines()[0]
    ipopt = disc_projection_problem().solve(
        method="ipopt", options={"hessian_approximation": "limited-memory"}
    )
    assert ipopt.extra["solver"]["method"] == "ipopt"
    assert ipopt.extra["solver"]["hessian"].startswith("limited-memory")
    assert "(solver: IPOPT)" in ipopt.summary_lines()[0]


def test_an_sqp_stalled_away_from_an_optimum_fails_naming_the_residuals():
    """Told (through the plugin options, which the SQP takes) that no step under 1e3 is
    worth taking, the SQP stops after its first step: the projection of (1, 2) on the
    constraint linearised at the start, ``x + y <= 1.5``, i.e. (0.25, 1.25), outside the disc
    (``x^2 + y^2 = 1.625``) and not stationary.  Not solved; the status names both."""
    problem = disc_projection_problem()
    problem.plugin_options = {"min_step_size": 1e3}
    outcome = problem.solve(method="sqp")
    assert not outcome.solved
    assert outcome.solver_status.startswith(
        "search direction too small (stalled) away from a first-order point (stationarity"
    )
    assert "primal violation" in outcome.solver_status
    assert outcome.variables["x"]["final"] == pytest.approx(0.25, abs=1e-7)
    assert outcome.variables["y"]["final"] == pytest.approx(1.25, abs=1e-7)
    first_order = outcome.extra["first_order"]
    assert first_order["primal_violation"] == pytest.approx(0.625, abs=1e-7)
    assert first_order["stationarity"] > 1e-2 and not first_order["passed"]


def test_plugin_options_the_sqp_does_not_have_are_refused_by_name():
    """IPOPT's options with the SQP are refused, never dropped: its plugin table, a casadi
    option the SQP has no use for and its ``options``; one of the SQP's own (a monotone
    line search) is passed and solves."""
    problem = nearest_point_problem("==")
    for option in ({"ipopt": {"tol": 1e-3}}, {"expand": True}):
        problem.plugin_options = option
        name = next(iter(option))
        with pytest.raises(ValueError, match=f"plugin option '{name}' is not one the Gauss-Newton"):
            problem.solve(method="sqp")
    problem.plugin_options = {}
    with pytest.raises(ValueError, match=r"options \['acceptable_tol'\] are IPOPT's"):
        problem.solve(method="sqp", options={"acceptable_tol": 1e-2})
    problem.plugin_options = {"merit_memory": 1}
    assert problem.solve(method="sqp").solved


def test_the_sqp_needs_a_least_squares_objective():
    problem = plano_convex_problem()
    with pytest.raises(ValueError, match="objective must be minimize_rms"):
        problem.solve(method="sqp")
    with pytest.raises(ValueError, match="method must be one of"):
        problem.solve(method="newton")


def test_a_constraint_or_objective_set_after_a_solve_is_in_the_next_solve():
    """The program is built once and kept for every solve of the problem: a constraint or
    objective given after a solve must rebuild it.  Unconstrained, the nearest point to
    (1, 2) is itself; with ``x + y <= 1``, the projection (0, 1); with the residuals moved
    to (-1, 0), that point (inside the half-plane)."""
    problem = DesignProblem([Variable("x", 0.5, -3.0, 3.0), Variable("y", 0.5, -3.0, 3.0)])
    x, y = problem.p[0], problem.p[1]
    problem.minimize_rms(casadi.vertcat(x - 1, y - 2))
    free = problem.solve(method="sqp")
    assert [free.variables[k]["final"] for k in "xy"] == pytest.approx([1.0, 2.0], abs=1e-6)
    problem.constrain("sum", x + y, "<=", 1.0)
    for method in ("sqp", "ipopt"):
        held = problem.solve(method=method)
        assert [held.variables[k]["final"] for k in "xy"] == pytest.approx([0.0, 1.0], abs=1e-6)
    slsqp = problem.solve_scipy(exact=True)
    assert [slsqp["variables"][k]["final"] for k in "xy"] == pytest.approx([0.0, 1.0], abs=1e-6)
    problem.minimize_rms(casadi.vertcat(x + 1, y))
    moved = problem.solve(method="sqp")
    assert [moved.variables[k]["final"] for k in "xy"] == pytest.approx([-1.0, 0.0], abs=1e-6)


def test_slsqp_counts_the_exact_derivative_evaluations_it_was_given():
    """``solve_scipy`` records scipy's derivative evaluations beside its function
    evaluations (``results.json``'s ``scipy`` block); the objective's gradient and the rows'
    Jacobian at a point come from one call of the shared derivative function (scipy asks
    for them apart: without the reuse, two calls or more per evaluation)."""
    problem = nearest_point_problem("<=")
    calls = []
    derivatives = problem.program()[0].derivatives
    problem.program()[0].derivatives = lambda *a: calls.append(a) or derivatives(*a)
    exact = problem.solve_scipy(exact=True)
    assert exact["derivative_evaluations"] >= len(calls) >= 1
