"""A design problem: named variables with bounds, an objective and constraints, solved by IPOPT.

The variables enter casadi ``Opti`` scaled, ``p = initial + half_range z`` with ``z`` in
``[-1, 1]``-sized boxes, so that a radius in metres and a thickness in millimetres weigh the
same to the solver; the objective is divided by its initial value and each constraint by its
bound (1 for a zero bound), so that IPOPT's tolerances are relative.  Derivatives are exact
(casadi's automatic differentiation through the symbolic ray grids,
:mod:`tiwfs.optics.raytrace.symbolic`).

Example::

    problem = DesignProblem([Variable("r1", 0.78, 0.5, 1.5, "m"), ...])
    p = problem.p                          # casadi MX column, SI, in the variables' order
    problem.minimize(arm.rms(p)[0], "rms_wfe", "m")
    problem.constrain("efl", efl(p), "==", 5.0)
    outcome = problem.solve()             # an OptimizationOutcome

:meth:`DesignProblem.solve_scipy` solves the same scaled problem with scipy.optimize
(finite-difference gradients), for the comparison ``tiwfs optimize --compare scipy`` reports.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from tiwfs.analysis.optimization.solver.outcome import OptimizationOutcome

#: IPOPT's return statuses in words; anything else is passed on as IPOPT spells it.
STATUS = {
    "Solve_Succeeded": "solved",
    "Solved_To_Acceptable_Level": "solved to IPOPT's acceptable level",
    "Infeasible_Problem_Detected": "infeasible: IPOPT found the constraints locally infeasible",
    "Maximum_Iterations_Exceeded": "iteration limit reached before convergence",
    "Restoration_Failed": "restoration failed: IPOPT could not regain feasibility",
    "Maximum_CpuTime_Exceeded": "time limit reached before convergence",
    "Search_Direction_Becomes_Too_Small": "search direction too small: stalled",
    "Invalid_Number_Detected": "invalid number (NaN or inf) in the model: a ray fails",
}

KINDS = ("==", "<=", ">=")


def _scalar(function: Callable[[np.ndarray], np.ndarray]) -> Callable[[np.ndarray], float]:
    """A compiled function's first output entry as a float."""
    return lambda p: float(function(p).ravel()[0])


@dataclass(frozen=True)
class Variable:
    """One design variable, SI.

    Raises
    ------
    ValueError
        For bounds not finite or not ``lower < upper``, or an initial value outside them.
    """

    name: str
    initial: float
    lower: float
    upper: float
    unit: str = ""

    def __post_init__(self) -> None:
        if not (math.isfinite(self.lower) and math.isfinite(self.upper)):
            raise ValueError(f"variable {self.name}: bounds must be finite")
        if not self.lower < self.upper:
            raise ValueError(
                f"variable {self.name}: lower bound {self.lower:g} must be below the upper "
                f"bound {self.upper:g} {self.unit}".rstrip()
            )
        if not self.lower <= self.initial <= self.upper:
            raise ValueError(
                f"variable {self.name}: initial value {self.initial:g} lies outside its bounds "
                f"[{self.lower:g}, {self.upper:g}] {self.unit}".rstrip()
            )


@dataclass(frozen=True)
class Constraint:
    """``expression kind bound``, ``kind`` one of :data:`KINDS`; ``tolerance`` relative."""

    name: str
    expression: Any
    kind: str
    bound: float
    tolerance: float = 1e-6

    @property
    def scale(self) -> float:
        """The bound's magnitude (1 for a zero bound): constraints are solved relative."""
        return abs(self.bound) or 1.0

    def satisfied(self, value: float) -> bool:
        """Whether ``value`` meets the constraint to ``tolerance`` (relative to the bound)."""
        slack = self.tolerance * self.scale
        if self.kind == "==":
            return abs(value - self.bound) <= slack
        return value <= self.bound + slack if self.kind == "<=" else value >= self.bound - slack


class DesignProblem:
    """Variables, one objective, constraints; solved by IPOPT (:meth:`solve`).

    Parameters
    ----------
    variables : sequence of Variable
    """

    def __init__(self, variables: Sequence[Variable]) -> None:
        import casadi

        names = [v.name for v in variables]
        if len(set(names)) != len(names):
            raise ValueError(f"variable names repeat: {names}")
        self.variables = tuple(variables)
        self.opti = casadi.Opti()
        count = len(variables)
        self.z = self.opti.variable(count)
        initial = np.array([v.initial for v in variables])
        self._half = np.array([(v.upper - v.lower) / 2 for v in variables])
        self._initial = initial
        self.p = initial + self._half * self.z
        lower = np.array([v.lower - v.initial for v in variables]) / self._half
        upper = np.array([v.upper - v.initial for v in variables]) / self._half
        self._box = (lower, upper)
        self.opti.subject_to(self.opti.bounded(lower, self.z, upper))
        self.opti.set_initial(self.z, np.zeros(count))
        self.objective: Any = None
        self.residuals: Any = None
        self.residual_jacobian: Any = None
        #: Options of casadi's IPOPT plugin (e.g. ``{"jit": True}``), added at :meth:`solve`.
        self.plugin_options: dict[str, Any] = {}
        self.objective_name, self.objective_unit = "objective", ""
        self.constraints: list[Constraint] = []

    def minimize(self, expression: Any, name: str = "objective", unit: str = "") -> None:
        """Set the objective (a scalar expression of :attr:`p`); IPOPT uses its exact Hessian."""
        self.objective, self.objective_name, self.objective_unit = expression, name, unit
        self.residuals = None

    def minimize_rms(
        self, residuals: Any, name: str = "rms", unit: str = "m", jacobian: Any = None
    ) -> None:
        """Minimise the RMS of a vector (or matrix) of ``residuals``: ``sqrt(mean(r^2))``.

        IPOPT then minimises the mean square with a Gauss-Newton Hessian ``2 J^T J / N``
        (exact first derivatives, ``J`` by forward differentiation): a wavefront's RMS is a
        least-squares objective, and its exact Hessian through a ray grid costs ten times
        its Jacobian while adding only the residuals' curvature, small near an optimum.
        ``jacobian`` (``d residuals / dp``, rows as ``vec(residuals)``), when given, is used
        for ``J`` instead of differentiating the residuals' graph.
        """
        import casadi

        flat = casadi.vec(residuals)
        self.objective = casadi.sqrt(casadi.sumsqr(flat) / flat.shape[0])
        self.objective_name, self.objective_unit = name, unit
        self.residuals = flat
        self.residual_jacobian = jacobian

    def constrain(
        self, name: str, expression: Any, kind: str, bound: float, tolerance: float = 1e-6
    ) -> None:
        """Add ``expression kind bound`` (``kind`` in :data:`KINDS`)."""
        if kind not in KINDS:
            raise ValueError(f"constraint {name}: kind must be one of {KINDS}, got {kind!r}")
        if any(c.name == name for c in self.constraints):
            raise ValueError(f"constraint {name} is given twice")
        self.constraints.append(Constraint(name, expression, kind, float(bound), tolerance))

    def function(self, expression: Any) -> Callable[[np.ndarray], np.ndarray]:
        """``expression`` as a numeric function of the SI variable values."""
        import casadi

        compiled = casadi.Function("f", [self.z], [expression])

        def evaluate(p: np.ndarray) -> np.ndarray:
            return np.asarray(compiled(self._to_z(p)), dtype=float)

        return evaluate

    def _to_z(self, p: np.ndarray) -> np.ndarray:
        return (np.asarray(p, dtype=float) - self._initial) / self._half

    def _scaled(self):
        """Objective over its initial magnitude, constraints over their bounds."""
        f0 = float(self.function(self.objective)(self._initial).ravel()[0])
        scale = 1.0 / abs(f0) if f0 else 1.0
        rows = [(c.expression - c.bound) / c.scale for c in self.constraints]
        return f0, scale, rows

    def solve(
        self,
        *,
        max_iterations: int = 200,
        tolerance: float = 1e-10,
        progress: Callable[[int, float, float], None] | None = None,
        options: dict | None = None,
    ) -> OptimizationOutcome:
        """Solve with IPOPT; a failure is reported in ``solver_status`` (the last iterate kept).

        ``progress(iteration, objective, violation)`` is called at each iteration.
        """
        import casadi

        if self.objective is None:
            raise ValueError("the problem has no objective: call minimize() first")
        started = time.perf_counter()
        f0, scale, rows = self._scaled()
        opti = self.opti
        plugin: dict[str, Any] = {"print_time": False}
        if self.residuals is None:
            opti.minimize(self.objective * scale)
        else:
            opti.minimize(casadi.sumsqr(self.residuals) / self.residuals.shape[0] * scale**2)
        for c, row in zip(self.constraints, rows, strict=True):
            if not casadi.depends_on(casadi.MX(row), self.z):
                # A quantity no variable moves (C_A from mirror counts) is checked in the
                # outcome, not solved: IPOPT takes no constant rows.
                continue
            opti.subject_to(
                row == 0 if c.kind == "==" else row <= 0 if c.kind == "<=" else row >= 0
            )
        if self.residuals is not None:
            plugin["hess_lag"] = self._gauss_newton(scale**2 / self.residuals.shape[0])
        settings = {
            "print_level": 0,
            "sb": "yes",
            "max_iter": int(max_iterations),
            "tol": tolerance,
            "acceptable_tol": 1e-9,
            "mu_strategy": "adaptive",
            **(options or {}),
        }
        plugin.update(self.plugin_options)
        opti.solver("ipopt", plugin, settings)
        if progress is not None:
            opti.callback(
                lambda i: progress(
                    int(i),
                    float(opti.debug.value(self.objective)),
                    self._violation(opti.debug.value),
                )
            )
        try:
            solution = opti.solve()
            value, stats = solution.value, solution.stats()
        except RuntimeError:  # IPOPT failed: the last iterate and its status are still there
            value, stats = opti.debug.value, opti.debug.stats()
        seconds = time.perf_counter() - started
        final = np.array(value(self.p), dtype=float).ravel()
        history = stats.get("iterations", {})
        return self._outcome(
            f0,
            final,
            int(stats.get("iter_count", len(history.get("obj", [])))),
            seconds,
            STATUS.get(stats.get("return_status", ""), str(stats.get("return_status", ""))),
            {
                "objective": [self._unscaled(v, scale) for v in history.get("obj", [])],
                "violation": list(history.get("inf_pr", [])),
            },
        )

    def _unscaled(self, value: float, scale: float) -> float:
        """The objective from IPOPT's scaled one (a mean square, for :meth:`minimize_rms`)."""
        return math.sqrt(max(value, 0.0)) / scale if self.residuals is not None else value / scale

    def _gauss_newton(self, weight: float):
        """IPOPT's ``hess_lag``: ``2 weight J^T J`` for the objective, exact for constraints."""
        import casadi

        opti = self.opti
        sigma = casadi.MX.sym("sigma")
        lam = casadi.MX.sym("lam", opti.g.shape[0])
        if self.residual_jacobian is None:
            jacobian = casadi.jacobian(self.residuals, opti.x)
        else:  # d r / dz = d r / dp  diag(half range)
            jacobian = casadi.mtimes(self.residual_jacobian, casadi.diag(casadi.DM(self._half)))
        hessian = sigma * 2 * weight * casadi.mtimes(jacobian.T, jacobian)
        hessian += casadi.hessian(casadi.dot(lam, opti.g), opti.x)[0]
        return casadi.Function("hess_lag", [opti.x, opti.p, sigma, lam], [casadi.triu(hessian)])

    def _violation(self, value: Callable[[Any], Any]) -> float:
        """Largest relative constraint violation at an iterate."""
        worst = 0.0
        for c in self.constraints:
            excess = (float(value(c.expression)) - c.bound) / c.scale
            worst = max(
                worst, abs(excess) if c.kind == "==" else excess if c.kind == "<=" else -excess
            )
        return worst

    def _gradients(self) -> dict[str, Callable[[np.ndarray], np.ndarray]]:
        """The objective's and each constraint's gradient in the scaled variables ``z``
        (compiled casadi functions of ``z``), by name (``"objective"`` for the objective)."""
        import casadi

        expressions = {c.name: c.expression for c in self.constraints}
        expressions["objective"] = self.objective
        compiled = {
            name: casadi.Function(f"d_{k}", [self.z], [casadi.gradient(casadi.MX(e), self.z)])
            for k, (name, e) in enumerate(expressions.items())
        }
        return {
            name: (lambda z, f=f: np.asarray(f(z), dtype=float).ravel())
            for name, f in compiled.items()
        }

    def _outcome(self, f0, final, iterations, seconds, status, history) -> OptimizationOutcome:
        """The outcome at ``final`` (SI variable values)."""
        constraints = {}
        for c in self.constraints:
            value = float(self.function(c.expression)(final).ravel()[0])
            constraints[c.name] = {
                "value": value,
                "bound": c.bound,
                "kind": c.kind,
                "satisfied": c.satisfied(value),
            }
        variables = {
            v.name: {
                "initial": v.initial,
                "final": float(x),
                "lower": v.lower,
                "upper": v.upper,
                "unit": v.unit,
            }
            for v, x in zip(self.variables, final, strict=True)
        }
        return OptimizationOutcome(
            objective_initial=f0,
            objective_final=float(self.function(self.objective)(final).ravel()[0]),
            iterations=iterations,
            seconds=seconds,
            solver_status=status,
            variables=variables,
            constraints=constraints,
            extra={
                "objective_name": self.objective_name,
                "objective_unit": self.objective_unit,
                "history": history,
            },
        )

    def solve_scipy(
        self,
        method: str = "SLSQP",
        max_iterations: int = 200,
        numeric: dict[str, Callable[[np.ndarray], float]] | None = None,
        exact: bool = False,
        trace: list | None = None,
    ) -> dict[str, Any]:
        """The same scaled problem by scipy.optimize, with finite-difference gradients or
        (``exact``) the exact gradients of the casadi expressions.

        Parameters
        ----------
        numeric : dict, optional
            ``"objective"`` and each constraint's name to a function of the SI variable
            values: how scipy evaluates them (the numpy engine, say).  Default: the compiled
            casadi functions, values only.  Not with ``exact``.
        exact : bool
            Give scipy the objective's and the constraints' exact gradients (casadi's reverse
            mode, compiled once): the same derivatives IPOPT has.
        trace : list, optional
            Appended with ``(seconds, SI variable values)`` at each iterate (scipy's
            ``callback``; seconds since the solve started), for time-to-objective studies.

        Returns
        -------
        dict
            The ``scipy`` block of ``results.json`` (figures at scipy's last iterate, by the
            casadi functions).
        """
        from scipy.optimize import Bounds, NonlinearConstraint, minimize

        if exact and numeric is not None:
            raise ValueError("exact gradients are the casadi expressions': give no numeric")
        f0, scale, _ = self._scaled()
        numeric = numeric or {
            c.name: _scalar(self.function(c.expression)) for c in self.constraints
        } | {"objective": _scalar(self.function(self.objective))}
        gradients = self._gradients() if exact else {}
        started = time.perf_counter()
        lower, upper = self._box

        def at(z: np.ndarray) -> np.ndarray:
            return self._initial + self._half * z

        nonlinear = []
        for c in self.constraints:
            low, high = {"==": (0.0, 0.0), "<=": (-np.inf, 0.0), ">=": (0.0, np.inf)}[c.kind]
            jacobian = (lambda z, g=gradients[c.name], c=c: g(z) / c.scale) if exact else "2-point"
            nonlinear.append(
                NonlinearConstraint(
                    lambda z, c=c: (numeric[c.name](at(z)) - c.bound) / c.scale,
                    low,
                    high,
                    jac=jacobian,
                )
            )
        result = minimize(
            lambda z: numeric["objective"](at(z)) * scale,
            np.zeros(len(self.variables)),
            jac=(lambda z: gradients["objective"](z) * scale) if exact else None,
            method=method,
            bounds=Bounds(lower, upper),
            constraints=nonlinear,
            callback=None
            if trace is None
            else lambda z: trace.append((time.perf_counter() - started, at(np.asarray(z)))),
            options={"maxiter": max_iterations, "ftol": 1e-14}
            if method == "SLSQP"
            else {"maxiter": max_iterations},
        )
        seconds = time.perf_counter() - started
        final = self._initial + self._half * np.clip(result.x, lower, upper)
        outcome = self._outcome(f0, final, int(result.nit), seconds, str(result.message), {})
        return {
            "method": method,
            "objective_initial": outcome.objective_initial,
            "objective_final": outcome.objective_final,
            "iterations": outcome.iterations,
            "function_evaluations": int(result.nfev),
            "seconds": seconds,
            "solver_status": "solved" if result.success else str(result.message),
            "variables": outcome.variables,
            "constraints": outcome.constraints,
        }
