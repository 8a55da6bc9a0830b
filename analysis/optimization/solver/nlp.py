"""The scaled nonlinear program both solvers of a :class:`DesignProblem` see.

A design problem's variables are ``z`` (``p = initial + half_range z``); the solvers work in
``y`` with ``z = D y``, ``D`` chosen so that every variable moves the residuals alike at the
start (:func:`sensitivity_scale`): a lens's curvatures move its wavefront a thousand times
more per unit of their range than its centre thicknesses do, and IPOPT on the range-scaled
problem spent 47-81 iterations (a third of them in line searches of nine backtracks) where
the sensitivity-scaled one needs 14-21.  :class:`ScaledNlp` holds ``y``, the objective, the
constraint rows and their bounds, once, for IPOPT (:meth:`ScaledNlp.ipopt`), the
Gauss-Newton SQP (:meth:`ScaledNlp.sqp`) and scipy's SLSQP (:meth:`ScaledNlp.functions`):
the same program; the SQP and SLSQP call the same compiled exact first derivatives
(:attr:`ScaledNlp.derivatives`, built once per program).  IPOPT's Gauss-Newton Hessian
function and each solver object are kept on the program by their options too, so that a
re-solve or a multi-start on one program builds them once.
"""

from __future__ import annotations

import contextlib
import functools
import json
import os
import sys
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from tiwfs.analysis.optimization.solver.gauss_newton import GaussNewtonSqp, SqpSettings, row_excess

#: How far inside its bound an inequality row is held (relative to the bound): an SQP
#: lands on an active bound, and the written design re-traced by the layout code then read
#: 2e-10 below a visibility bound the solver's model met exactly.
INSIDE = 1e-8
#: Each constraint kind's row bounds (rows are ``(expression - bound) / scale``).
ROW_BOUNDS = {"==": (0.0, 0.0), "<=": (-np.inf, -INSIDE), ">=": (INSIDE, np.inf)}
#: The first-order level an SQP stalled short of its own tolerance must reach to count as
#: solved: each KKT residual of the scaled program (objective over its start value, rows
#: over their bounds) at most this (IPOPT's default ``acceptable_tol``).
ACCEPTABLE = 1e-6
#: The solvers' return statuses in words (IPOPT's names, which the SQP shares, and its own
#: QP failure).
STATUS = {
    "Solve_Succeeded": "solved",
    "Solved_To_Acceptable_Level": "solved to IPOPT's acceptable level",
    "Infeasible_Problem_Detected": "infeasible: IPOPT found the constraints locally infeasible",
    "Maximum_Iterations_Exceeded": "iteration limit reached before convergence",
    "Restoration_Failed": "restoration failed: IPOPT could not regain feasibility",
    "Maximum_CpuTime_Exceeded": "time limit reached before convergence",
    "Search_Direction_Becomes_Too_Small": "search direction too small (stalled)",
    "Invalid_Number_Detected": "invalid number (NaN or inf) in the model: a ray fails",
    "Qp_Failed": "the step's QP failed (qpOASES): the rows' linearisation may be infeasible",
}
STALL = "Search_Direction_Becomes_Too_Small"
#: The SQP's stops short of its tolerance: a stall, judged by the first-order test, and
#: the iteration limit, a failure whatever the residuals (as IPOPT's iteration limit is).
SHORT_STOPS = (STALL, "Maximum_Iterations_Exceeded")


def sensitivity_scale(jacobian: np.ndarray | None, count: int) -> np.ndarray:
    """``D``: the median column norm of ``jacobian`` (residuals by ``z``) over each column's
    norm, so that ``y = z / D`` moves the residuals alike in every direction; ones without a
    Jacobian, and for a column that moves nothing (a variable only constraints see)."""
    if jacobian is None:
        return np.ones(count)
    norms = np.linalg.norm(np.asarray(jacobian, dtype=float), axis=0)
    moving = np.isfinite(norms) & (norms > 0)
    if not moving.any():
        return np.ones(count)
    scale = np.ones(count)
    scale[moving] = np.median(norms[moving]) / norms[moving]
    return scale


@dataclass
class ScaledNlp:
    """``min f(y)`` subject to ``lower_g <= g(y) <= upper_g`` and ``lower_y <= y <= upper_y``.

    ``f`` is the objective over its start value (the mean square over the start's, for a
    least-squares objective), ``g`` the constraint rows any variable moves, each over its
    bound; ``constraints`` the problem's constraints those rows are, in order.
    """

    y: Any
    scale: np.ndarray
    f: Any
    g: Any
    constraints: tuple
    lower_y: np.ndarray
    upper_y: np.ndarray
    #: For a least-squares objective ``f = weight |residuals|^2``: the residuals of ``y``,
    #: their Jacobian by ``y`` (the Gauss-Newton Hessian ``2 weight J^T J``) and the weight.
    residuals: Any = None
    jacobian_y: Any = None
    weight: float | None = None
    #: :meth:`sqp`'s and :meth:`ipopt`'s solvers and iteration callbacks, by their options.
    _solvers: dict = field(default_factory=dict, init=False, repr=False)

    @functools.cached_property
    def derivatives(self) -> Any:
        """``y -> (f, grad f, g, jac g)``, and for a least-squares objective the
        Gauss-Newton Hessian ``2 weight J^T J`` fifth (``J`` the residuals' Jacobian),
        compiled once: the exact first derivatives the SQP (its whole evaluation of an
        iterate), SLSQP (:meth:`functions`) and the first-order test (:meth:`first_order`)
        call, so that each solve is given the same ones.  For least squares the gradient is
        ``2 weight J^T r`` from the one forward sweep that gives ``J`` (the same numbers as
        the reverse sweep, to rounding, at the cost of ``J`` alone); ``J`` itself stays
        inside (a 745 x 6 matrix on the achromat cost 0.3 ms a call to hand to numpy)."""
        import casadi

        outputs = [self.f, None, self.g, self._jac_g]
        if self.jacobian_y is None:
            outputs[1] = casadi.gradient(self.f, self.y)
        else:
            outputs[1] = 2 * self.weight * casadi.mtimes(self.jacobian_y.T, self.residuals)
            outputs.append(2 * self.weight * casadi.mtimes(self.jacobian_y.T, self.jacobian_y))
        return casadi.Function("nlp_derivatives", [self.y], outputs)

    @functools.cached_property
    def _jac_g(self) -> Any:
        """The rows' Jacobian by ``y``, an expression shared by :attr:`derivatives` and
        :attr:`row_jacobian`."""
        import casadi

        return casadi.jacobian(self.g, self.y)

    @functools.cached_property
    def row_jacobian(self) -> Any:
        """``y -> jac g`` compiled alone (the rows are a few rays: 2 % of an evaluation's
        cost) and mapped over ``2 n`` points (``y`` the columns of an ``n x 2n`` matrix,
        the Jacobians side by side): the SQP's central differences of the rows' curvature
        in one call."""
        import casadi

        single = casadi.Function("nlp_row_jacobian", [self.y], [self._jac_g])
        return single.map(2 * self.y.shape[0])

    @functools.cached_property
    def values(self) -> Any:
        """``y -> (f, g)`` compiled once: the values scipy asks for (:meth:`functions`)
        where it does not ask for the derivatives."""
        import casadi

        return casadi.Function("nlp_fg", [self.y], [self.f, self.g])

    @property
    def row_bounds(self) -> tuple[np.ndarray, np.ndarray]:
        """``(lower_g, upper_g)`` of the rows, by kind."""
        bounds = np.array([ROW_BOUNDS[c.kind] for c in self.constraints]).reshape(-1, 2)
        return bounds[:, 0], bounds[:, 1]

    def violation(self, rows: np.ndarray) -> float:
        """The largest relative violation of the rows ``g(y)``."""
        return float(row_excess(rows, *self.row_bounds).max(initial=0.0))

    @functools.cached_property
    def gauss_newton(self) -> Any:
        """IPOPT's ``hess_lag``: the upper triangle of ``2 weight J^T J`` for the objective
        and the rows' exact curvature (differentiated symbolically) times their
        multipliers, ``(y, p, sigma, lam) -> hessian``, built once and kept."""
        import casadi

        sigma = casadi.MX.sym("sigma")
        lam = casadi.MX.sym("lam", self.g.shape[0])
        jacobian = self.jacobian_y
        hessian = sigma * 2 * self.weight * casadi.mtimes(jacobian.T, jacobian)
        if self.g.shape[0]:
            hessian += casadi.hessian(casadi.dot(lam, self.g), self.y)[0]
        p = casadi.MX.sym("p", 0, 1)
        return casadi.Function("hess_lag", [self.y, p, sigma, lam], [casadi.triu(hessian)])

    def _kept_solver(
        self, key: tuple, build: Callable[[dict], Any], options: dict, on_iterate: Callable | None
    ) -> tuple[Any, Any]:
        """The solver ``build(options)`` for ``key`` (its options, written out), built once
        and kept; its iteration callback, when ``on_iterate`` is given, is the kept solver's
        own, pointed at this solve's ``on_iterate``."""
        written = json.dumps([*key, on_iterate is not None], sort_keys=True, default=repr)
        if written not in self._solvers:
            callback = None
            if on_iterate is not None:
                callback = _Iterations(self.y.shape[0], self.g.shape[0], on_iterate)
                options = {**options, "iteration_callback": callback}
            # The callback object must outlive the solver: casadi keeps a raw pointer.
            self._solvers[written] = build(options), callback
        solver, callback = self._solvers[written]
        if callback is not None:
            callback.on_iterate = on_iterate
        return solver, callback

    def solver_record(
        self, method: str, tolerance: float, max_iterations: int, options: dict | None = None
    ) -> dict[str, Any]:
        """``results.json``'s ``solver``: which solver ran on the program, its Hessian
        (``options``: IPOPT's), tolerance, iteration limit and how far inside its bound an
        inequality row is held (:data:`INSIDE`)."""
        if (options or {}).get("hessian_approximation") == "limited-memory":
            hessian = "limited-memory (IPOPT's quasi-Newton)"
        elif method == "sqp":
            hessian = (
                "Gauss-Newton (2 J^T J / N) plus the constraint rows' curvature, by central "
                "differences of their exact Jacobian"
            )
        elif self.jacobian_y is not None:
            hessian = "Gauss-Newton (2 J^T J / N) plus the constraint rows' exact curvature"
        else:
            hessian = "exact"
        return {
            "method": method,
            "name": "Gauss-Newton SQP, QPs by qpOASES" if method == "sqp" else "IPOPT",
            "hessian": hessian,
            "tolerance": float(tolerance),
            "max_iterations": int(max_iterations),
            "inequality_inside": INSIDE,
        }

    def sqp(self, settings: dict, on_iterate: Callable | None, plugin: dict | None = None):
        """The Gauss-Newton SQP on the program
        (:class:`~tiwfs.analysis.optimization.solver.gauss_newton.GaussNewtonSqp`): each
        iterate one call of :attr:`derivatives`, each step the QP (qpOASES) of the rows'
        linearisation with the Hessian ``2 weight J^T J`` plus the rows' curvature (without
        it the SQP crept linearly along a curved active row, 82-96 iterations for 5-6 on the
        disc projection), a line search on the l1 merit.  Its stop is the exact first-order
        one (the gradient and the rows' Jacobian are exact; only the objective's curvature
        is Gauss-Newton's).  ``settings`` and ``plugin`` are
        :class:`~tiwfs.analysis.optimization.solver.gauss_newton.SqpSettings`' fields; one
        it does not have is a :class:`ValueError` naming it.

        Returns
        -------
        GaussNewtonSqp
            Built once per settings and kept on the program (a re-solve reuses it and its
            QP), pointed at this solve's ``on_iterate``.
        """
        chosen = SqpSettings.from_options({**settings, **(plugin or {})})
        key = json.dumps(["sqp", repr(chosen)])
        if key not in self._solvers:
            import casadi

            n, m = self.y.shape[0], self.g.shape[0]
            shape = {"h": casadi.Sparsity.dense(n, n), "a": casadi.Sparsity.dense(m, n)}
            # qpOASES prints its licence banner when its first problem is set up, at the
            # first call: made here, on a problem of zeros, with the output sent away.
            with _quiet_stdout():
                qp = casadi.conic(
                    "step", "qpoases", shape, {"printLevel": "none", "error_on_fail": False}
                )
                qp(h=np.eye(n), a=np.zeros((m, n)), lba=-1.0, uba=1.0, lbx=-1.0, ubx=1.0)
            self._solvers[key] = GaussNewtonSqp(self.derivatives, self.row_jacobian, m, chosen, qp)
        solver = self._solvers[key]
        solver.on_iterate = on_iterate
        return solver

    def first_order(self, result: dict) -> dict[str, float]:
        """The KKT residuals at a solver's ``result`` (``x``, ``lam_g``, ``lam_x``; casadi's
        signs: a multiplier is positive against an upper bound): ``stationarity``, the
        largest component of ``grad f + J_g^T lam_g + lam_x``; ``complementarity``, the
        largest ``|lam|`` times its distance to the bound it holds (at most 1: a multiplier
        against an infinite bound counts whole); ``primal_violation``, the rows' and the
        box's largest violation.  Evaluated here from the program, not the solver's own."""
        y = np.asarray(result["x"], dtype=float).ravel()
        lam_g = np.asarray(result["lam_g"], dtype=float).ravel()
        lam_x = np.asarray(result["lam_x"], dtype=float).ravel()
        _, gradient, rows, jacobian = self.derivatives(y)[:4]
        rows = np.asarray(rows, dtype=float).ravel()
        stationarity = np.asarray(gradient, dtype=float).ravel() + lam_x
        if rows.size:
            stationarity += np.asarray(jacobian, dtype=float).T @ lam_g
        lower_g, upper_g = self.row_bounds
        values = np.concatenate([rows, y])
        lam = np.concatenate([lam_g, lam_x])
        bound = np.where(
            lam > 0,
            np.concatenate([upper_g, self.upper_y]),
            np.concatenate([lower_g, self.lower_y]),
        )
        distance = np.minimum(np.nan_to_num(np.abs(values - bound), nan=1.0, posinf=1.0), 1.0)
        box = np.maximum(self.lower_y - y, y - self.upper_y).max(initial=0.0)
        return {
            "stationarity": float(np.abs(stationarity).max(initial=0.0)),
            "complementarity": float((np.abs(lam) * distance).max(initial=0.0)),
            "primal_violation": float(max(self.violation(rows), box, 0.0)),
        }

    def short_stop(self, return_status: str, result: dict) -> tuple[str, dict] | None:
        """For an SQP stop short of its tolerance (:data:`SHORT_STOPS`): the status in
        words and the record of the first-order residuals (:meth:`first_order`).  A stall
        is ``"solved to the acceptable level: ..."`` where every residual is at most
        :data:`ACCEPTABLE`, the stop and the residual that failed otherwise; the iteration
        limit is a failure, its residuals named.  None for any other stop."""
        if return_status not in SHORT_STOPS:
            return None
        stop = STATUS[return_status]
        residuals = self.first_order(result)
        failed = [k for k, v in residuals.items() if not v <= ACCEPTABLE]
        figures = ", ".join(f"{k.replace('_', ' ')} {v:.2g}" for k, v in residuals.items())
        if return_status != STALL:
            test = "none: an iteration limit is a failure whatever the residuals (as IPOPT's)"
            record = {"stop": stop, "test": test, "level": None, **residuals, "passed": False}
            return f"{stop} ({figures})", record
        test = (
            f"KKT residuals of the scaled program (objective over its start value, rows over "
            f"their bounds) at most {ACCEPTABLE:g}: stationarity, complementarity, primal "
            f"violation"
        )
        record = {
            "stop": stop,
            "test": test,
            "level": ACCEPTABLE,
            **residuals,
            "passed": not failed,
        }
        if failed:
            named = ", ".join(f"{k.replace('_', ' ')} {residuals[k]:.2g}" for k in failed)
            status = f"{stop} away from a first-order point ({named} > {ACCEPTABLE:g})"
        else:
            status = (
                f"solved to the acceptable level: {stop} at a first-order point "
                f"({figures}, each <= {ACCEPTABLE:g})"
            )
        return status, record

    def ipopt(
        self, plugin: dict, settings: dict, on_iterate: Callable | None, gauss_newton: bool
    ) -> tuple[Any, Any]:
        """casadi's IPOPT on the program; ``on_iterate(f, g)`` at every iteration.

        Parameters
        ----------
        plugin : dict
            casadi's nlpsol options.
        settings : dict
            IPOPT's own options.
        on_iterate : callable or None
            Called with the objective and the rows at each iteration.
        gauss_newton : bool
            The Gauss-Newton Hessian (:attr:`gauss_newton`, a least-squares objective);
            False: IPOPT's exact Hessian.

        Returns
        -------
        tuple
            casadi's ``nlpsol`` object, built once per options and kept on the program, and
            its iteration callback (None without ``on_iterate``).
        """
        import casadi

        options = {**plugin, "ipopt": settings}

        def build(options: dict) -> Any:
            if gauss_newton:
                options = {**options, "hess_lag": self.gauss_newton}
            nlp = {"x": self.y, "f": self.f, "g": self.g}
            return casadi.nlpsol("design", "ipopt", nlp, options)

        key = ("ipopt", gauss_newton, options)
        return self._kept_solver(key, build, options, on_iterate)

    def functions(self) -> dict[str, Callable[[np.ndarray], np.ndarray]]:
        """``f``, ``g``, ``grad_f`` and ``jac_g`` of ``y`` as numpy functions (scipy's), each
        evaluated once per point: scipy asks for ``f`` and ``g``, ``grad_f`` and ``jac_g`` at
        the same point in separate calls.  The derivatives come from :attr:`derivatives`,
        whose call also gives ``f`` and ``g`` at its point; the values elsewhere from
        :attr:`values`, compiled when first asked for.

        Returns
        -------
        dict
            ``"f"``, ``"g"``, ``"grad_f"``, ``"jac_g"`` to functions of ``y`` returning float
            arrays, sharing one cache of the last point asked.
        """
        kept: dict[str, Any] = {}  # the last point's outputs, by name

        def at(y: np.ndarray, name: str) -> np.ndarray:
            key = np.asarray(y, dtype=float).tobytes()
            if kept.get("y") != key:
                kept.clear()
                kept["y"] = key
            if name not in kept:
                if name in ("f", "g"):
                    names, outputs = ("f", "g"), self.values(y)
                else:
                    names, outputs = ("f", "grad_f", "g", "jac_g"), self.derivatives(y)[:4]
                pairs = zip(names, outputs, strict=True)
                kept.update((k, np.asarray(v, dtype=float)) for k, v in pairs)
            return kept[name]

        return {name: functools.partial(at, name=name) for name in ("f", "g", "grad_f", "jac_g")}


def _iterations_class():
    """:class:`casadi.Callback` subclass for IPOPT's per-iteration call (defined lazily: casadi
    is imported only where a problem is solved)."""
    import casadi

    class Iterations(casadi.Callback):
        def __init__(self, nx: int, ng: int, on_iterate: Callable) -> None:
            casadi.Callback.__init__(self)
            self.nx, self.ng, self.on_iterate = nx, ng, on_iterate
            self.construct("iterations", {})

        def get_n_in(self) -> int:
            return casadi.nlpsol_n_out()

        def get_n_out(self) -> int:
            return 1

        def get_name_in(self, i: int) -> str:
            return casadi.nlpsol_out(i)

        def get_name_out(self, i: int) -> str:
            return "ret"

        def get_sparsity_in(self, i: int):
            name = casadi.nlpsol_out(i)
            sizes = {"f": 1, "x": self.nx, "lam_x": self.nx, "g": self.ng, "lam_g": self.ng}
            return casadi.Sparsity.dense(sizes[name], 1) if name in sizes else casadi.Sparsity(0, 0)

        def eval(self, arg):
            self.on_iterate(float(arg[1]), np.asarray(arg[2], dtype=float).ravel())
            return [0]

    return Iterations


def _Iterations(nx: int, ng: int, on_iterate: Callable):  # noqa: N802 (a class, made lazily)
    return _iterations_class()(nx, ng, on_iterate)


@contextlib.contextmanager
def _quiet_stdout() -> Iterator[None]:
    """The process's standard output (file descriptor 1, where C code prints) sent to the
    null device meanwhile; left as it is where there is no descriptor 1 (a daemon).  C's
    buffered output is flushed before the descriptor is given back: written to a file or a
    pipe, qpOASES's banner otherwise waited in the buffer and came out at the end."""
    if sys.stdout is not None:  # None where the process started without descriptor 1
        sys.stdout.flush()
    try:
        saved = os.dup(1)
    except OSError:
        yield
        return
    try:
        with open(os.devnull, "w") as null:
            os.dup2(null.fileno(), 1)
            yield
    finally:
        _flush_c_output()
        os.dup2(saved, 1)
        os.close(saved)


def _flush_c_output() -> None:
    """``fflush(NULL)``: every C stream's buffer written out (nothing where the C library
    cannot be loaded by name, as on Windows)."""
    import ctypes

    try:
        ctypes.CDLL(None).fflush(None)
    except (OSError, TypeError, AttributeError):
        pass
