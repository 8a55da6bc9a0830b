"""The Gauss-Newton SQP (tiwfs.analysis.optimization.solver.gauss_newton) on problems whose
answers are known in closed form, through plain numpy callables (no traced model)."""

import casadi
import numpy as np
import pytest

from tiwfs.analysis.optimization.solver.gauss_newton import (
    EIGEN_FLOOR,
    GaussNewtonSqp,
    SqpSettings,
    _convex,
)


def solver_for(residuals, jacobian, rows, row_jacobian, n, m, **settings) -> GaussNewtonSqp:
    """The SQP on ``f = |r|^2 / 2`` under the rows, from numpy callables (the rows'
    Jacobian mapped over the columns of its argument by a loop)."""

    def evaluate(y):
        r, jac_r = residuals(y), jacobian(y)
        return 0.5 * r @ r, jac_r.T @ r, rows(y), row_jacobian(y), jac_r.T @ jac_r

    def mapped(points):
        return np.hstack([row_jacobian(points[:, k]) for k in range(points.shape[1])])

    shape = {"h": casadi.Sparsity.dense(n, n), "a": casadi.Sparsity.dense(m, n)}
    qp = casadi.conic("qp", "qpoases", shape, {"printLevel": "none", "error_on_fail": False})
    return GaussNewtonSqp(evaluate, mapped, m, SqpSettings(**settings), qp)


def no_rows(y):
    return np.zeros(0)


def no_row_jacobian(y):
    return np.zeros((0, y.size))


BOX = (-10.0 * np.ones(3), 10.0 * np.ones(3))


def test_linear_least_squares_is_solved_in_one_step_to_lstsq():
    """Residuals ``A y - b``: the Gauss-Newton Hessian is exact, so the first step lands on
    numpy's least-squares solution (an independent solver) and the second iterate stops."""
    rng = np.random.default_rng(7)
    a, b = rng.normal(size=(12, 3)), rng.normal(size=12)
    sqp = solver_for(lambda y: a @ y - b, lambda y: a, no_rows, no_row_jacobian, 3, 0, tol_du=1e-10)
    result = sqp(x0=np.zeros(3), lbx=BOX[0], ubx=BOX[1], lbg=[], ubg=[])
    np.testing.assert_allclose(result["x"], np.linalg.lstsq(a, b, rcond=None)[0], atol=1e-10)
    assert sqp.stats()["return_status"] == "Solve_Succeeded"
    assert sqp.stats()["iter_count"] == 1


def test_rosenbrock_as_least_squares_reaches_its_minimum():
    """Rosenbrock's function ``(1 - x)^2 + 100 (y - x^2)^2`` as residuals ``(1 - x,
    10 (y - x^2))`` from (-1.2, 1): the minimum (1, 1), f = 0."""

    def residuals(v):
        return np.array([1 - v[0], 10 * (v[1] - v[0] ** 2)])

    def jacobian(v):
        return np.array([[-1.0, 0.0], [-20 * v[0], 10.0]])

    sqp = solver_for(residuals, jacobian, no_rows, no_row_jacobian, 2, 0, tol_du=1e-12)
    result = sqp(x0=[-1.2, 1.0], lbx=[-5, -5], ubx=[5, 5], lbg=[], ubg=[])
    np.testing.assert_allclose(result["x"], [1.0, 1.0], atol=1e-9)
    assert sqp.stats()["return_status"] == "Solve_Succeeded"


def test_a_curved_row_gives_the_analytic_projection_and_multiplier():
    """The point of the circle ``x^2 + y^2 = 1`` nearest to (3, 4): (0.6, 0.8); the
    multiplier of the row against ``f = |r|^2 / 2`` is ``(|p| - 1) / 2 = 2``."""
    target = np.array([3.0, 4.0])
    sqp = solver_for(
        lambda v: v - target,
        lambda v: np.eye(2),
        lambda v: np.array([v @ v]),
        lambda v: 2 * v.reshape(1, 2),
        2,
        1,
        tol_du=1e-12,
    )
    result = sqp(x0=[1.0, 0.0], lbx=[-5, -5], ubx=[5, 5], lbg=[1.0], ubg=[1.0])
    np.testing.assert_allclose(result["x"], [0.6, 0.8], atol=1e-10)
    assert result["lam_g"] == pytest.approx([2.0], rel=1e-8)
    assert sqp.stats()["iter_count"] <= 10


def test_the_rows_curvature_by_differences_is_the_analytic_hessian():
    """``sum lam_i H(g_i)`` for ``g = (x^2 y, sin(x) + y^3)`` against its closed form."""

    def row_jacobian(v):
        x, y = v
        return np.array([[2 * x * y, x**2], [np.cos(x), 3 * y**2]])

    sqp = solver_for(lambda v: v, lambda v: np.eye(2), lambda v: v, row_jacobian, 2, 2)
    point, lam = np.array([0.7, -1.3]), np.array([0.4, -2.5])
    x, y = point
    exact = lam[0] * np.array([[2 * y, 2 * x], [2 * x, 0.0]]) + lam[1] * np.array(
        [[-np.sin(x), 0.0], [0.0, 6 * y]]
    )
    np.testing.assert_allclose(sqp._curvature(point, lam), exact, rtol=1e-7, atol=1e-9)


def test_a_trial_where_the_model_fails_is_never_taken():
    """The residual ``sqrt(2 - x)`` (with ``x - 3``) has no derivative from x = 2 on and
    is NaN beyond, where the full first step from 0 lands (the Gauss-Newton step aims at
    x = 3.5): the line search backs off into the domain, and the minimum, at its edge, is
    approached from inside until the step stalls; no iterate is non-finite."""
    seen = []

    def residuals(v):
        return np.array([np.sqrt(2 - v[0]) if v[0] <= 2 else np.nan, v[0] - 3])

    def jacobian(v):
        return np.array([[-0.5 / np.sqrt(2 - v[0]) if v[0] < 2 else np.nan], [1.0]])

    sqp = solver_for(residuals, jacobian, no_rows, no_row_jacobian, 1, 0, tol_du=1e-10)
    sqp.on_iterate = lambda f, g: seen.append(f)
    result = sqp(x0=[0.0], lbx=[-5], ubx=[5], lbg=[], ubg=[])
    assert np.isfinite(seen).all() and len(seen) > 2
    assert 1.99 < result["x"][0] < 2.0
    assert sqp.stats()["return_status"] == "Search_Direction_Becomes_Too_Small"


def test_the_iteration_limit_is_reported_as_such():
    def residuals(v):
        return np.array([1 - v[0], 10 * (v[1] - v[0] ** 2)])

    def jacobian(v):
        return np.array([[-1.0, 0.0], [-20 * v[0], 10.0]])

    sqp = solver_for(residuals, jacobian, no_rows, no_row_jacobian, 2, 0, max_iter=1)
    sqp(x0=[-1.2, 1.0], lbx=[-5, -5], ubx=[5, 5], lbg=[], ubg=[])
    assert sqp.stats()["return_status"] == "Maximum_Iterations_Exceeded"
    assert sqp.stats()["iter_count"] == 1


def test_an_unknown_option_is_refused_naming_it_and_the_known_ones():
    with pytest.raises(ValueError, match="'merit_mem' is not one the Gauss-Newton SQP .*merit"):
        SqpSettings.from_options({"merit_mem": 3})
    assert SqpSettings.from_options({"beta": 0.5}).beta == 0.5


@pytest.mark.parametrize(
    ("option", "value", "limit"),
    [("merit_memory", 0, ">= 1"), ("beta", 1.0, "in \\(0, 1\\)"), ("tol_du", -1e-9, ">= 0")],
)
def test_an_option_out_of_its_range_is_refused_naming_it_the_value_and_the_limit(
    option, value, limit
):
    with pytest.raises(ValueError, match=f"SQP option {option} = {value!r} must be {limit}"):
        SqpSettings.from_options({option: value})


def test_convexifying_leaves_a_definite_hessian_and_raises_negative_eigenvalues():
    rng = np.random.default_rng(3)
    q = np.linalg.qr(rng.normal(size=(4, 4)))[0]
    definite = (q * [4.0, 3.0, 2.0, 1.0]) @ q.T
    np.testing.assert_array_equal(_convex(definite), definite)
    indefinite = (q * [4.0, 3.0, -2.0, 0.0]) @ q.T
    values = np.linalg.eigvalsh(_convex(indefinite))
    np.testing.assert_allclose(np.sort(values), [4 * EIGEN_FLOOR] * 2 + [3.0, 4.0], atol=1e-15)
