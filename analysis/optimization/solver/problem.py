"""A design problem: named variables with bounds, an objective and constraints, solved by
IPOPT or the Gauss-Newton SQP.

The variables are scaled, ``p = initial + half_range z`` with ``z`` in ``[-1, 1]``-sized
boxes, and the solvers move ``y = z / D``, ``D`` equalising the residuals' sensitivity to each
(:mod:`~tiwfs.analysis.optimization.solver.nlp`); the objective is divided by its initial
value and each constraint by its bound (1 for a zero bound), so that the tolerances are
relative.  Derivatives are exact (casadi's automatic differentiation through the symbolic ray
grids, :mod:`tiwfs.optics.raytrace.symbolic`).

Example::

    problem = DesignProblem([Variable("r1", 0.78, 0.5, 1.5, "m"), ...])
    p = problem.p                          # casadi MX column, SI, in the variables' order
    problem.minimize(arm.rms(p)[0], "rms_wfe", "m")
    problem.constrain("efl", efl(p), "==", 5.0)
    outcome = problem.solve()             # an OptimizationOutcome

:meth:`DesignProblem.solve_scipy` solves the same scaled program with scipy.optimize (finite
differences, or the SQP's exact first derivatives), for ``tiwfs optimize --compare scipy`` and
``benchmarks/bench_optimize.py``: :mod:`~tiwfs.analysis.optimization.solver.scipy_driver`.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from tiwfs.analysis.optimization.solver import scipy_driver
from tiwfs.analysis.optimization.solver.nlp import STATUS, ScaledNlp, sensitivity_scale
from tiwfs.analysis.optimization.solver.outcome import OptimizationOutcome

KINDS = ("==", "<=", ">=")
#: :meth:`DesignProblem.solve`'s solvers: IPOPT, or the Gauss-Newton SQP (``gauss_newton.py``).
METHODS = ("ipopt", "sqp")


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
        count = len(variables)
        self.z = casadi.MX.sym("z", count)
        initial = np.array([v.initial for v in variables])
        self._half = np.array([(v.upper - v.lower) / 2 for v in variables])
        self._initial = initial
        self.p = initial + self._half * self.z
        lower = np.array([v.lower - v.initial for v in variables]) / self._half
        upper = np.array([v.upper - v.initial for v in variables]) / self._half
        self._box = (lower, upper)
        #: IPOPT's statistics of the last :meth:`solve` (evaluation counts and times).
        self.stats: dict[str, Any] = {}
        self.objective: Any = None
        self.residuals: Any = None
        self.residual_jacobian: Any = None
        #: Options of casadi's solver plugin (e.g. ``{"jit": True}``), added at :meth:`solve`.
        self.plugin_options: dict[str, Any] = {}
        self.objective_name, self.objective_unit = "objective", ""
        self.constraints: list[Constraint] = []
        self._program: tuple | None = None  # :meth:`program`'s, until the problem changes

    def minimize(self, expression: Any, name: str = "objective", unit: str = "") -> None:
        """Set the objective (a scalar expression of :attr:`p`); IPOPT uses its exact Hessian."""
        self.objective, self.objective_name, self.objective_unit = expression, name, unit
        self.residuals, self._program = None, None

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
        self.residuals, self.residual_jacobian = flat, jacobian
        self._program = None

    def constrain(
        self, name: str, expression: Any, kind: str, bound: float, tolerance: float = 1e-6
    ) -> None:
        """Add ``expression kind bound`` (``kind`` in :data:`KINDS`)."""
        if kind not in KINDS:
            raise ValueError(f"constraint {name}: kind must be one of {KINDS}, got {kind!r}")
        if any(c.name == name for c in self.constraints):
            raise ValueError(f"constraint {name} is given twice")
        self.constraints.append(Constraint(name, expression, kind, float(bound), tolerance))
        self._program = None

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

    def program(self) -> tuple[ScaledNlp, float, float, float]:
        """The scaled program every solve of the problem is given, built once.

        Kept until the objective or a constraint changes, with what it keeps (its compiled
        derivatives, Hessian functions and solver objects: :class:`ScaledNlp`).

        Returns
        -------
        tuple
            ``(nlp, f0, scale, fixed)``: the program the solvers see (:class:`ScaledNlp`),
            the objective's start value, its scale (1 over its magnitude) and the largest
            violation of the rows no variable moves (checked, not solved).
        """
        if self._program is None:
            self._program = self._build_nlp()
        return self._program

    def _build_nlp(self) -> tuple[ScaledNlp, float, float, float]:
        import casadi

        f0, scale, rows = self._scaled()
        moving, fixed = [], 0.0
        for c, row in zip(self.constraints, rows, strict=True):
            if casadi.depends_on(casadi.MX(row), self.z):
                moving.append((c, row))
            else:  # C_A from mirror counts: IPOPT takes no constant rows
                fixed = max(fixed, self._violation(lambda e: self.function(e)(self._initial), [c]))
        jacobian = None
        if self.residuals is None:
            objective = self.objective * scale
        else:
            objective = casadi.sumsqr(self.residuals) / self.residuals.shape[0] * scale**2
            if self.residual_jacobian is None:
                jacobian = casadi.jacobian(self.residuals, self.z)
            else:  # d r / dz = d r / dp  diag(half range)
                jacobian = casadi.mtimes(self.residual_jacobian, casadi.diag(casadi.DM(self._half)))
        count = len(self.variables)
        start = None
        if jacobian is not None:
            start = np.array(casadi.Function("j", [self.z], [jacobian])(np.zeros(count)))
        diagonal = sensitivity_scale(start, count)
        y = casadi.MX.sym("y", count)
        expressions = [objective, casadi.vertcat(*[row for _, row in moving])]
        if jacobian is not None:
            expressions += [jacobian, self.residuals]
        z_of_y = casadi.DM(diagonal) * y
        substituted = casadi.substitute(expressions, [self.z], [z_of_y])
        nlp = ScaledNlp(
            y=y,
            scale=diagonal,
            f=substituted[0],
            g=substituted[1],
            constraints=tuple(c for c, _ in moving),
            lower_y=self._box[0] / diagonal,
            upper_y=self._box[1] / diagonal,
        )
        if jacobian is not None:  # f = weight |r|^2, the mean square over its start value
            nlp.jacobian_y = casadi.mtimes(substituted[2], casadi.diag(casadi.DM(diagonal)))
            nlp.residuals = substituted[3]
            nlp.weight = scale**2 / self.residuals.shape[0]
        return nlp, f0, scale, fixed

    def solve(
        self,
        *,
        max_iterations: int = 200,
        tolerance: float = 1e-10,
        progress: Callable[[int, float, float], None] | None = None,
        options: dict | None = None,
        method: str = "ipopt",
    ) -> OptimizationOutcome:
        """Solve with IPOPT or (``method="sqp"``, a :meth:`minimize_rms` objective) the
        Gauss-Newton SQP (:meth:`ScaledNlp.sqp`); a failure is its ``solver_status``.

        ``progress(iteration, objective, violation)`` is called at each iteration, from the
        values the solver has (nothing is evaluated again for it).  The solver's evaluation
        counts and times are left in :attr:`stats`.  ``options`` are IPOPT's (refused with
        ``"sqp"``); :attr:`plugin_options` go to either solver (one the SQP does not have
        is refused by name).  An SQP stalled is solved where the last iterate passes the
        first-order test (:meth:`ScaledNlp.short_stop`; at its iteration limit it has failed,
        as IPOPT), in ``extra["first_order"]``; which solver ran in ``extra["solver"]``.
        The outcome's ``seconds`` is the whole call's; ``extra["setup_seconds"]`` the part
        spent building the program and the solver, which only the first solve of a problem
        (and of each set of solver options) pays: later ones reuse them.
        """
        if self.objective is None:
            raise ValueError("the problem has no objective: call minimize() first")
        if method not in METHODS:
            raise ValueError(f"method must be one of {METHODS}, got {method!r}")
        if method == "sqp" and self.residuals is None:
            raise ValueError("method 'sqp' is Gauss-Newton's: the objective must be minimize_rms")
        if method == "sqp" and options:
            raise ValueError(f"options {sorted(options)} are IPOPT's: not with method 'sqp'")
        started = time.perf_counter()
        nlp, f0, scale, fixed = self.program()
        on_iterate = None
        # IPOPT keeps its iterates' history in its statistics; the SQP does not: the
        # callback records it.
        recorded: dict[str, list] = {"obj": [], "inf_pr": []}
        if progress is not None or method == "sqp":
            count = iter(range(10**9))

            def on_iterate(f: float, rows: np.ndarray) -> None:
                violation = max(nlp.violation(rows), fixed)
                recorded["obj"].append(f)
                recorded["inf_pr"].append(violation)
                if progress is not None:
                    progress(next(count), self._unscaled(f, scale), violation)

        if method == "sqp":
            settings = {"max_iter": int(max_iterations), "tol_du": tolerance, "tol_pr": 1e-10}
            solver = nlp.sqp(settings, on_iterate, self.plugin_options)
        else:
            solver, _callback = self._ipopt(nlp, max_iterations, tolerance, options, on_iterate)
        lower_g, upper_g = nlp.row_bounds
        solving = time.perf_counter()
        result = solver(
            x0=np.zeros(len(self.variables)),
            lbx=nlp.lower_y,
            ubx=nlp.upper_y,
            lbg=lower_g,
            ubg=upper_g,
        )
        stats = solver.stats()
        # The solve proper (the program and the solver built before it: the set-up).
        self.stats = {**stats, "t_wall_solve": time.perf_counter() - solving}
        seconds = time.perf_counter() - started
        final = self.si_values(nlp, np.array(result["x"], dtype=float).ravel())
        history = stats.get("iterations", recorded)
        status = str(stats.get("return_status", ""))
        short = nlp.short_stop(status, result) if method == "sqp" else None
        outcome = self.outcome_at(
            f0,
            final,
            int(stats.get("iter_count", len(history.get("obj", [])))),
            seconds,
            # A status without words is passed on as the solver spells it.
            STATUS.get(status, status) if short is None else short[0],
            {
                "objective": [self._unscaled(v, scale) for v in history.get("obj", [])],
                "violation": list(history.get("inf_pr", [])),
            },
        )
        outcome.extra["solver"] = nlp.solver_record(method, tolerance, max_iterations, options)
        # What of ``seconds`` went into building the program and the solver (0 where an
        # earlier solve of the same problem built them).
        outcome.extra["setup_seconds"] = solving - started
        if short is not None:  # which test the stop passed or failed, with its residuals
            outcome.extra["first_order"] = short[1]
        return outcome

    def _ipopt(self, nlp: ScaledNlp, max_iterations, tolerance, options, on_iterate):
        """casadi's IPOPT on ``nlp`` (the Gauss-Newton Hessian for a least-squares
        objective) and its iteration callback."""
        plugin: dict[str, Any] = {"print_time": False}
        settings = {
            "print_level": 0,
            "sb": "yes",
            "max_iter": int(max_iterations),
            "tol": tolerance,
            "acceptable_tol": 1e-9,
            "mu_strategy": "adaptive",
            # Try the watchdog after one shortened step: without it IPOPT crept along a
            # curved constraint for 17 iterations of 1/512 steps on the achromat.
            "watchdog_shortened_iter_trigger": 1,
            **(options or {}),
        }
        plugin.update(self.plugin_options)
        return nlp.ipopt(plugin, settings, on_iterate, self.residuals is not None)

    def si_values(self, nlp: ScaledNlp, y: np.ndarray) -> np.ndarray:
        """The SI variable values at the solvers' ``y``, clipped to the bounds.

        Parameters
        ----------
        nlp : ScaledNlp
            The program ``y`` belongs to (:meth:`program`).
        y : numpy.ndarray
            The solvers' variables.

        Returns
        -------
        numpy.ndarray
            The SI values, in the variables' order.
        """
        z = np.clip(nlp.scale * np.asarray(y, dtype=float), *self._box)
        return self._initial + self._half * z

    def _unscaled(self, value: float, scale: float) -> float:
        """The objective from IPOPT's scaled one (a mean square, for :meth:`minimize_rms`)."""
        return math.sqrt(max(value, 0.0)) / scale if self.residuals is not None else value / scale

    def _violation(self, value: Callable[[Any], Any], constraints=None) -> float:
        """Largest relative violation at an iterate of ``constraints`` (default: all)."""
        worst = 0.0
        for c in self.constraints if constraints is None else constraints:
            excess = (float(np.ravel(value(c.expression))[0]) - c.bound) / c.scale
            worst = max(
                worst, abs(excess) if c.kind == "==" else excess if c.kind == "<=" else -excess
            )
        return worst

    def outcome_at(
        self,
        f0: float,
        final: np.ndarray,
        iterations: int,
        seconds: float,
        status: str,
        history: dict[str, list],
    ) -> OptimizationOutcome:
        """The outcome at ``final``: the objective and every constraint evaluated there.

        Parameters
        ----------
        f0 : float
            The objective at the start.
        final : numpy.ndarray
            The SI variable values the solver ended at (:meth:`si_values`).
        iterations : int
            The solver's iterations.
        seconds : float
            The solve's wall time.
        status : str
            The solver's status in words.
        history : dict
            ``"objective"`` and ``"violation"`` per iteration (may be empty).

        Returns
        -------
        OptimizationOutcome
        """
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

    #: The same scaled program :meth:`solve` solves, by scipy.optimize
    #: (:func:`~tiwfs.analysis.optimization.solver.scipy_driver.solve_scipy`, this problem its
    #: first argument).
    solve_scipy = scipy_driver.solve_scipy
