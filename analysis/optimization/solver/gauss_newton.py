"""The Gauss-Newton SQP: a sequential-quadratic-programming solver for a least-squares
objective under nonlinear constraint rows, built on one compiled function per iterate.

Each iterate is one call of the program's compiled derivatives (``f``, its gradient, the
rows, their Jacobian and ``2 w J^T J`` of the residuals' Jacobian ``J``, from one sweep of
the traced model:
:attr:`~tiwfs.analysis.optimization.solver.nlp.ScaledNlp.derivatives`); the step is the QP
of the rows' linearisation (qpOASES, through casadi's ``conic``) with the Hessian
``2 w J^T J`` plus the rows' curvature times their multipliers, that curvature by central
differences of the rows' exact Jacobian (a small function: the rows are a few rays; a
symbolic Hessian of them cost more to build than a whole solve).  The step is globalised
by a line search on the l1 merit ``f + sigma |violation|_1`` against the largest merit of
the last few iterates, judged with the current penalty ``sigma`` (a non-monotone rule: a
monotone one cut the full steps near a curved active row to a few per cent, the Maratos
effect, and crept), with a limited number of backtracks after which the last trial is
taken.  casadi's ``sqpmethod`` ran the same kind of iteration with two compiled calls an
iterate (its ``jac_fg`` and its ``hess_lag``) and a set-up of its own as long as the
solve; this one is called and returns like a casadi ``nlpsol`` (``solver(x0=, lbx=, ubx=,
lbg=, ubg=)``, :meth:`GaussNewtonSqp.stats`), with IPOPT's status names.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass, fields
from typing import Any

import numpy as np

#: Central-difference step of the rows' curvature, relative to ``max(1, |y|)`` (the scaled
#: variables, ranges of order one): the difference's truncation error, ``h^2`` of the third
#: derivative, is then about 1e-8 of the curvature, its rounding 1e-12 / h.
CURVATURE_STEP = 1e-4
#: Eigenvalues of the Hessian below this fraction of its largest are raised to it (the
#: rows' curvature times a large multiplier can make the Lagrangian indefinite; a convex QP
#: has one solution and qpOASES solves it).
EIGEN_FLOOR = 1e-12
#: The largest relative rounding noise of the objective a step can be lost in: the traced
#: paths' rounding (5 m to 1e-16 against residuals of a nanometre) moved the achromat's
#: objective by 2e-7 of it between points 1e-8 apart near its optimum.  A step whose
#: quadratic model predicts a change below this, and whose evaluated change differs from
#: the prediction by more than the prediction, is lost in the noise; more such steps in a
#: row than the merit memory, the rows met, and the solve has stalled (the first-order
#: test then judges the iterate).
MERIT_NOISE = 1e-6
#: Backtracks allowed where the trial point's rays fail (a non-finite merit is never taken).
FAILED_TRIALS = 30


@dataclass(frozen=True)
class SqpSettings:
    """The SQP's stopping and line-search settings.

    Attributes
    ----------
    max_iter : int
        Iteration limit (a failure when reached).
    tol_du : float
        Stop when the Lagrangian's gradient (with the QP's multipliers) is at most this...
    tol_pr : float
        ... and the rows' largest relative violation at most this.
    min_step_size : float
        A step whose largest component is below this ends the solve, stalled.
    merit_memory : int
        A trial is judged against the largest of this many last merits.
    max_iter_ls : int
        Backtracks before the last trial is taken.
    beta : float
        Each backtrack's factor on the step.
    c1 : float
        Armijo's fraction of the merit's predicted decrease.
    """

    max_iter: int = 100
    tol_du: float = 1e-6
    tol_pr: float = 1e-10
    min_step_size: float = 1e-10
    merit_memory: int = 4
    max_iter_ls: int = 3
    beta: float = 0.8
    c1: float = 1e-4

    def __post_init__(self) -> None:
        limits = {
            "max_iter": (self.max_iter >= 0, ">= 0"),
            "tol_du": (self.tol_du >= 0, ">= 0"),
            "tol_pr": (self.tol_pr >= 0, ">= 0"),
            "min_step_size": (self.min_step_size >= 0, ">= 0"),
            "merit_memory": (self.merit_memory >= 1, ">= 1"),
            "max_iter_ls": (self.max_iter_ls >= 0, ">= 0"),
            "beta": (0 < self.beta < 1, "in (0, 1)"),
            "c1": (0 < self.c1 < 1, "in (0, 1)"),
        }
        for name, (holds, limit) in limits.items():
            if not holds:
                raise ValueError(f"SQP option {name} = {getattr(self, name)!r} must be {limit}")

    @classmethod
    def from_options(cls, options: dict[str, Any]) -> SqpSettings:
        """The settings with ``options`` (a study's or a problem's plugin options) applied.

        Raises
        ------
        ValueError
            Naming an option the SQP does not have, and those it has.
        """
        known = [f.name for f in fields(cls)]
        for name in options:
            if name not in known:
                raise ValueError(
                    f"plugin option {name!r} is not one the Gauss-Newton SQP understands "
                    f"(it takes {', '.join(known)}); it is IPOPT's or misspelt: give it with "
                    f'method "ipopt", or leave it out'
                )
        return cls(**options)


class GaussNewtonSqp:
    """A Gauss-Newton SQP on a scaled program, called like a casadi ``nlpsol``.

    Parameters
    ----------
    evaluate : callable
        ``y -> (f, grad_f, g, jac_g, gauss_newton)``: the objective ``w |r|^2``, its
        gradient, the rows, their Jacobian and the Gauss-Newton Hessian ``2 w J^T J``, at
        one point.
    row_jacobian : callable
        ``Y -> [jac_g(Y[:, 0]), jac_g(Y[:, 1]), ...]`` side by side, for the ``2 n``
        columns of ``Y`` (the curvature's central differences in one call).
    rows : int
        The number of constraint rows.
    settings : SqpSettings
        Stops and line search.
    qp : casadi.Function
        The step's dense QP solver (casadi's ``conic``, qpOASES) for this program's size.
    """

    def __init__(
        self,
        evaluate: Callable[[np.ndarray], tuple],
        row_jacobian: Callable[[np.ndarray], Any],
        rows: int,
        settings: SqpSettings,
        qp: Any,
    ) -> None:
        self.evaluate, self.row_jacobian = evaluate, row_jacobian
        self.rows, self.settings, self.qp = int(rows), settings, qp
        #: Called with the objective and the rows at the start and after every step.
        self.on_iterate: Callable[[float, np.ndarray], None] | None = None
        self._stats: dict[str, Any] = {}

    def stats(self) -> dict[str, Any]:
        """The last solve's ``return_status``, ``iter_count``, and for each part
        (``evaluate``, ``curvature``, ``qp``) its calls ``n_call_*`` and seconds
        ``t_wall_*``."""
        return dict(self._stats)

    def __call__(self, *, x0, lbx, ubx, lbg, ubg) -> dict[str, np.ndarray]:
        """Solve from ``x0`` within the box ``[lbx, ubx]`` and the rows' ``[lbg, ubg]``.

        Returns
        -------
        dict
            ``x``, ``f``, ``g``, ``lam_g``, ``lam_x`` (casadi's signs: a multiplier is
            positive against an upper bound) at the last iterate; the stop in
            :meth:`stats`.
        """
        counts = {"evaluate": 0, "curvature": 0, "qp": 0}
        seconds = dict.fromkeys(counts, 0.0)

        def timed(part: str, function: Callable, *args, **keywords) -> Any:
            began = time.perf_counter()
            value = function(*args, **keywords)
            counts[part] += 1
            seconds[part] += time.perf_counter() - began
            return value

        def at(y: np.ndarray) -> _Point:
            return _Point.of(y, timed("evaluate", self.evaluate, y))

        lbx, ubx = np.asarray(lbx, dtype=float).ravel(), np.asarray(ubx, dtype=float).ravel()
        lbg, ubg = np.asarray(lbg, dtype=float).ravel(), np.asarray(ubg, dtype=float).ravel()
        point = at(np.clip(np.asarray(x0, dtype=float).ravel(), lbx, ubx))
        qp = self.qp
        s = self.settings
        lam_g, lam_x = np.zeros(self.rows), np.zeros(point.y.size)
        sigma, remembered, iterations, status = 0.0, [], 0, "Maximum_Iterations_Exceeded"
        taken = None  # the last step taken
        quiet = 0  # how many steps in a row were lost in the objective's rounding
        self._report(point)
        while True:
            if not point.finite:
                status = "Invalid_Number_Detected"
                break
            # The first-order test at this iterate with the last QP's multipliers: their
            # error is that of the Hessian times the step, not the step's size.
            stationarity = point.grad_f + point.jac_g.T @ lam_g + lam_x
            violation = _violation(point.g, lbg, ubg)
            if np.abs(stationarity).max(initial=0.0) <= s.tol_du and violation <= s.tol_pr:
                status = "Solve_Succeeded"
                break
            if taken is not None and np.abs(taken).max(initial=0.0) < s.min_step_size:
                status = "Search_Direction_Becomes_Too_Small"
                break
            if iterations >= s.max_iter:
                break
            hessian = point.gauss_newton
            if np.any(lam_g):
                curvature = timed("curvature", self._curvature, point.y, lam_g)
                if np.isfinite(curvature).all():  # else a ray failed at a shifted point:
                    hessian = hessian + curvature  # the Gauss-Newton part alone
            hessian = _convex(hessian)
            solution = timed("qp", qp, h=hessian, g=point.grad_f, a=point.jac_g,
                             lba=lbg - point.g, uba=ubg - point.g,
                             lbx=lbx - point.y, ubx=ubx - point.y)  # fmt: skip
            if not qp.stats()["success"]:
                status = "Qp_Failed"
                break
            step = np.asarray(solution["x"], dtype=float).ravel()
            lam_g = np.asarray(solution["lam_a"], dtype=float).ravel()
            lam_x = np.asarray(solution["lam_x"], dtype=float).ravel()
            sigma = max(sigma, 1.01 * np.abs(lam_g).max(initial=0.0))
            l1 = _l1_violation(point.g, lbg, ubg)
            # The last iterates' objectives and violations, judged by the current penalty.
            remembered = [*remembered, (point.f, l1)][-s.merit_memory :]
            reference = max(f + sigma * v for f, v in remembered)
            slope = float(point.grad_f @ step) - sigma * l1
            before = point
            point, taken = self._line_search(point, step, at, reference, slope, sigma, lbg, ubg)
            iterations += 1
            self._report(point)
            # The objective's change against its quadratic model along the step taken: where
            # the model predicts less than the noise could hide and the evaluation disagrees
            # with it by more than its own size, the step was lost in the rounding.
            model = float(before.grad_f @ taken + taken @ hessian @ taken / 2)
            change = point.f - before.f
            lost = (
                violation <= s.tol_pr
                and abs(model) <= MERIT_NOISE * abs(before.f)
                and abs(change - model) > abs(model)
            )
            quiet = quiet + 1 if lost else 0
            if quiet > s.merit_memory:
                status = "Search_Direction_Becomes_Too_Small"
                break
        self._stats = {
            "return_status": status,
            "iter_count": iterations,
            "success": status == "Solve_Succeeded",
            **{f"n_call_{k}": v for k, v in counts.items()},
            **{f"t_wall_{k}": v for k, v in seconds.items()},
        }
        return {"x": point.y, "f": point.f, "g": point.g, "lam_g": lam_g, "lam_x": lam_x}

    def _line_search(self, point, step, at, reference, slope, sigma, lbg, ubg):
        """The trial ``point + t step`` taken: the first whose merit is within Armijo's
        fraction of the predicted decrease ``slope`` of ``reference``, or the last of
        ``max_iter_ls`` backtracks (a non-finite trial is never taken)."""
        s, t, backtracks = self.settings, 1.0, 0
        while True:
            trial = at(point.y + t * step)
            merit = trial.f + sigma * _l1_violation(trial.g, lbg, ubg)
            sufficient = merit <= reference + s.c1 * t * slope
            if trial.finite and (sufficient or backtracks >= s.max_iter_ls):
                return trial, t * step
            if backtracks >= s.max_iter_ls + FAILED_TRIALS:
                return trial, t * step  # non-finite: the loop stops on it
            backtracks += 1
            t *= s.beta

    def _curvature(self, y: np.ndarray, lam: np.ndarray) -> np.ndarray:
        """``sum_i lam_i H(g_i)`` by central differences of the rows' Jacobian, symmetrised."""
        n = y.size
        steps = CURVATURE_STEP * np.maximum(1.0, np.abs(y))
        shifts = np.concatenate([np.diag(steps), -np.diag(steps)], axis=1)
        jacobians = np.asarray(self.row_jacobian(y[:, None] + shifts), dtype=float)
        ahead, behind = jacobians[:, : n * n].reshape(-1, n, n), jacobians[:, n * n :]
        behind = behind.reshape(-1, n, n)
        # Column j of the curvature: (jac_g(y + h_j e_j) - jac_g(y - h_j e_j))^T lam / 2 h_j.
        curvature = np.einsum("i,ijk->kj", lam, ahead - behind) / (2 * steps)
        return (curvature + curvature.T) / 2

    def _report(self, point: _Point) -> None:
        if self.on_iterate is not None:
            self.on_iterate(point.f, point.g)


@dataclass
class _Point:
    """One iterate and the program's values and derivatives there."""

    y: np.ndarray
    f: float
    grad_f: np.ndarray
    g: np.ndarray
    jac_g: np.ndarray
    gauss_newton: np.ndarray

    @classmethod
    def of(cls, y: np.ndarray, values: tuple) -> _Point:
        """The point ``y`` with ``values``, the evaluation's ``(f, grad_f, g, jac_g,
        gauss_newton)``."""
        f, grad_f, g, jac_g, gauss_newton = (np.asarray(v, dtype=float) for v in values)
        g = g.ravel()
        jac_g = jac_g.reshape(g.size, y.size)
        return cls(y, float(f.ravel()[0]), grad_f.ravel(), g, jac_g, gauss_newton)

    @property
    def finite(self) -> bool:
        """Whether the values and every derivative are finite (no ray failed)."""
        arrays = (self.grad_f, self.g, self.jac_g, self.gauss_newton)
        return bool(np.isfinite(self.f) and all(np.isfinite(a).all() for a in arrays))


def row_excess(rows: np.ndarray, lower: np.ndarray, upper: np.ndarray) -> np.ndarray:
    """Each row's violation of its bounds (0 where it meets them)."""
    rows = np.asarray(rows, dtype=float).ravel()
    return np.maximum(np.maximum(rows - upper, lower - rows), 0.0)


def _violation(rows: np.ndarray, lower: np.ndarray, upper: np.ndarray) -> float:
    """The rows' largest violation of their bounds."""
    return float(row_excess(rows, lower, upper).max(initial=0.0))


def _l1_violation(rows: np.ndarray, lower: np.ndarray, upper: np.ndarray) -> float:
    """The sum of the rows' violations of their bounds."""
    return float(row_excess(rows, lower, upper).sum())


def _convex(hessian: np.ndarray) -> np.ndarray:
    """``hessian`` with its eigenvalues below :data:`EIGEN_FLOOR` of the largest raised to
    it (unchanged where none is)."""
    values, vectors = np.linalg.eigh(hessian)
    floor = EIGEN_FLOOR * max(np.abs(values).max(initial=0.0), 1e-300)
    if values.min(initial=np.inf) >= floor:
        return hessian
    return (vectors * np.maximum(values, floor)) @ vectors.T
