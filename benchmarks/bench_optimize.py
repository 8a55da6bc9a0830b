"""Time to the same objective on every shipped design study: the Gauss-Newton SQP, IPOPT and
SLSQP, the SQP and SLSQP given the same exact derivative functions, built once.

Each shipped design study (``analysis/examples/optimize_*.toml`` of kind ``"design"``: the
achromat's two glass pairs, the M2 refocus, the singlet) is solved for each of its starts
from the same point, on the same scaled program (``solver/nlp.py``: the same variables and
their scaling, bounds, constraint rows and objective, the mean square WFE over its start
value), by:

* the Gauss-Newton SQP (``DesignProblem.solve(method="sqp")``, ``solver/gauss_newton.py``:
  each iterate one call of the compiled derivatives, each step qpOASES's QP with the Hessian
  ``2 J^T J / N`` from the exact residual Jacobian plus the constraint rows' curvature, by
  central differences of their exact Jacobian; what ``tiwfs optimize`` does for a
  least-squares study);
* IPOPT through casadi with the same Gauss-Newton Hessian (the study's IPOPT options; IPOPT
  derives its own first derivatives from the same expressions, in its set-up);
* scipy SLSQP with the exact derivatives of the same program (``DesignProblem.solve_scipy(
  exact=True)``: the objective's gradient and the constraints' Jacobian by the one compiled
  function ``ScaledNlp.derivatives`` the SQP evaluates its iterates with; BFGS for the
  curvature);
* with ``--finite-differences``, SLSQP with finite differences of the same compiled values.

Before each solve the program and (for the SQP and SLSQP, exact) its compiled first
derivatives are built, timed (``shared [s]``): the same work for every solver, not the
optimiser's (IPOPT's and finite differences' ``shared`` is the program alone).  The
target is the best final objective of them all; a solver's time to it is the wall time of
its first iterate within 0.1 % of it with every constraint met (to 1e-6 of its bound), read
from its iterates' trace (the casadi solvers' per-iteration callback, scipy's
``callback``):

* ``(a) [s]``: from the solver's call, the shared derivative construction excluded; the
  solver's own set-up is in it (``own set-up [s]``: the SQP's rows' Jacobian function and
  its QP object with qpOASES; IPOPT's Hessian and derivatives; SLSQP's, its compiled
  values function, is not split out);
* ``(b) [s]``: the same with the shared construction added (the whole cost of a solve).

A solver that never gets there is shown so, with its final objective.  Where SLSQP does not
reach the target, the second row of each start times every solver to SLSQP's own best (its
lowest feasible iterate's objective, median over the repeats; 0.1 %).  Each solve is repeated
(``--repeats``, interleaved: SQP, IPOPT, SLSQP, ... again) and medians shown; ``x`` is
SLSQP's median over the solver's, in the column beside it.  ``iter``: iterations; ``evals``:
calls of the values function, ``derivs``: of the derivatives (``+h``: Hessians, the SQP's
rows' curvature by differences or IPOPT's Hessian function; scipy's ``nfev`` and ``njev``).
The load average is printed before each study and at the end; compare the ratios, taken in
the same run.

``--resolve`` adds, under the SQP's and IPOPT's rows, a second solve of the same problem
(``re-solve``): its own set-up (the program, its Hessian function and casadi's solver object
are kept from the first, so only the call's bookkeeping is left) and its (a) and (b), the
first solve's ``shared`` added, against SLSQP's first solve.

``--calls`` prints, for each achromat start first, the compiled functions' cost per call at
the start point (medians of 50 interleaved calls): the shared derivatives (with the
Gauss-Newton Hessian, gradient ``2 w J^T r``), the same first derivatives by casadi's
reverse sweep (what SLSQP was given before), the values and the rows' Jacobian mapped over
the SQP's 12 shifted points; and the two gradients' largest relative difference.

``--profile`` adds, for one solve of each, where its time goes: own set-up, evaluations,
derivatives and the solver's own algebra (casadi's per-function statistics; scipy's calls of
the same compiled functions, timed).

    python benchmarks/bench_optimize.py [--repeats 5] [--finite-differences] [--profile]
                                        [--resolve] [--calls]
"""

from __future__ import annotations

import argparse
import os
import statistics
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from tiwfs.analysis.optimization.design.run import study_problems
from tiwfs.analysis.optimization.design.study import HESSIANS, parse_design_study
from tiwfs.analysis.optimization.solver.nlp import ScaledNlp
from tiwfs.analysis.optimization.solver.outcome import OptimizationOutcome
from tiwfs.analysis.optimization.solver.problem import DesignProblem
from tiwfs.optics.io.toml_input import TomlDocument

EXAMPLES = Path(__file__).resolve().parents[1] / "analysis/examples"
STUDIES = ("optimize_achromat.toml", "optimize_m2.toml", "optimize_singlet.toml")
#: Within this fraction of the target objective, and constraints met to this of their bound.
OBJECTIVE_TOLERANCE, FEASIBILITY = 1e-3, 1e-6
#: Each solver's statistics (``n_call_*``, ``t_wall_*``) of each share of
#: :func:`profile_once`: the SQP's own parts, casadi's functions for IPOPT.
COUNTED = {
    "sqp": {"evaluations": (), "derivatives": ("evaluate",), "hessians": ("curvature",)},
    "ipopt": {
        "evaluations": ("nlp_f", "nlp_g", "nlp_fg"),
        "derivatives": ("nlp_grad_f", "nlp_jac_g", "nlp_jac_fg"),
        "hessians": ("nlp_hess_l",),
    },
}
SQP, IPOPT, SLSQP, FD = (
    "Gauss-Newton SQP, exact",
    "IPOPT, exact",
    "SLSQP, exact",
    "SLSQP, FD of casadi values",
)


@dataclass
class Run:
    """One solve: ``shared`` seconds (the program and its derivatives, built before it),
    ``trace`` ``[(seconds since the solver's call, objective, violation)]``, the final
    objective, the solver call's seconds and its own set-up's (None: not split out),
    iterations, ``evals``, ``derivs`` and ``hessians`` (calls of each compiled function);
    ``resolved``: a second solve of the same problem, its own set-up and its trace (None:
    not run)."""

    shared: float
    trace: list
    final: float
    seconds: float
    own_setup: float | None
    iterations: int
    evals: int
    derivs: int
    hessians: int | None
    resolved: tuple[float, list] | None = None


def build_shared(problem: DesignProblem, name: str) -> float:
    """Build ``problem``'s program (``DesignProblem.program``) and, for the two solvers given
    them (the SQP and SLSQP, exact), its compiled first derivatives; their seconds."""
    began = time.perf_counter()
    nlp = problem.program()[0]
    if name in (SQP, SLSQP):
        nlp.derivatives  # noqa: B018 (built here, once: the shared derivative functions)
    return time.perf_counter() - began


def run_once(name: str, spec, make, resolve: bool = False) -> Run:
    """One solve by ``name`` of a fresh problem ``make()``, its program (and, for the two
    given them, its compiled first derivatives) built and timed first; with ``resolve``,
    the SQP's and IPOPT's second solve of the same problem timed too (``Run.resolved``)."""
    problem = make()
    objective = problem.function(problem.objective)
    shared = build_shared(problem, name)
    if name in (SQP, IPOPT):
        outcome, trace = traced_solve(problem, name, spec)
        calls = shares(problem.stats, name, "n_call")
        again = traced_solve(problem, name, spec) if resolve else None
        resolved = None if again is None else (again[0].extra["setup_seconds"], again[1])
        return Run(shared, trace, outcome.objective_final, outcome.seconds,
                   outcome.extra["setup_seconds"], outcome.iterations, calls["evaluations"],
                   calls["derivatives"], calls["hessians"], resolved)  # fmt: skip
    iterates: list = []
    result = problem.solve_scipy(max_iterations=spec.max_iterations, exact=name == SLSQP,
                                 trace=iterates)  # fmt: skip
    compiled = {id(c.expression): problem.function(c.expression) for c in problem.constraints}

    def violation(p: np.ndarray) -> float:
        return problem._violation(lambda e: compiled[id(e)](p).ravel()[0])

    trace = [(t, float(objective(p).ravel()[0]), violation(p)) for t, p in iterates]
    return Run(shared, trace, result["objective_final"], result["seconds"], None,
               result["iterations"], result["function_evaluations"],
               result["derivative_evaluations"], None)  # fmt: skip


def shares(stats: dict, name: str, kind: str) -> dict:
    """The solver ``name``'s statistics ``kind`` (``n_call`` or ``t_wall``) summed by share
    (:data:`COUNTED`)."""
    counted = COUNTED["sqp" if name == SQP else "ipopt"]
    return {share: sum(stats.get(f"{kind}_{n}", 0) for n in names)
            for share, names in counted.items()}  # fmt: skip


def traced_solve(problem: DesignProblem, name: str, spec) -> tuple[OptimizationOutcome, list]:
    """``problem.solve`` by the SQP or IPOPT (``name``) with the study's settings, and its
    iterates' trace ``[(seconds since the call, objective, violation)]``."""
    trace, started = [], time.perf_counter()

    def progress(iteration: int, value: float, violation: float) -> None:
        trace.append((time.perf_counter() - started, value, violation))

    method = "sqp" if name == SQP else "ipopt"
    options = None if name == SQP else HESSIANS[spec.hessian]
    outcome = problem.solve(max_iterations=spec.max_iterations, tolerance=spec.tolerance,
                            progress=progress, options=options, method=method)  # fmt: skip
    return outcome, trace


def profile_once(name: str, spec, make) -> dict[str, float]:
    """Where one solve's time goes, seconds: ``shared`` (the program and its compiled
    derivatives, built first), ``set-up`` (the solver's own, before the solve proper),
    ``evaluations`` (objective and rows), ``derivatives`` (gradients, Jacobians, the
    Gauss-Newton Hessian), ``solver`` (the rest: the QPs, BFGS, line searches and the
    solver's own bookkeeping); ``total`` is the solver call's (shared excluded); ``count``:
    the objective evaluations."""
    problem = make()
    shared = build_shared(problem, name)
    if name in (SQP, IPOPT):
        method = "sqp" if name == SQP else "ipopt"
        options = None if name == SQP else HESSIANS[spec.hessian]
        outcome = problem.solve(max_iterations=spec.max_iterations, tolerance=spec.tolerance,
                                options=options, method=method)  # fmt: skip
        spent = shares(problem.stats, name, "t_wall")
        spent["derivatives"] += spent.pop("hessians")
        count = shares(problem.stats, name, "n_call")
        total, solve = outcome.seconds, problem.stats["t_wall_solve"]
        return {"shared": shared, "set-up": outcome.extra["setup_seconds"], **spent,
                "solver": solve - sum(spent.values()), "total": total,
                "count": count["evaluations"] + count["derivatives"]}  # fmt: skip
    spent = {"evaluations": 0.0, "derivatives": 0.0, "first": None, "count": 0}
    functions = ScaledNlp.functions

    def timed(nlp) -> dict:  # the compiled functions scipy is given, timed as it calls them
        def wrap(key, f):
            def call(y):
                began = time.perf_counter()
                spent["first"] = began if spent["first"] is None else spent["first"]
                value = f(y)
                spent["evaluations" if key in ("f", "g") else "derivatives"] += (
                    time.perf_counter() - began
                )
                spent["count"] += key == "f"
                return value

            return call

        return {key: wrap(key, f) for key, f in functions(nlp).items()}

    ScaledNlp.functions = timed
    try:
        started = time.perf_counter()
        result = problem.solve_scipy(max_iterations=spec.max_iterations, exact=True)
    finally:
        ScaledNlp.functions = functions
    total, setup = result["seconds"], spent["first"] - started
    used = spent["evaluations"] + spent["derivatives"]
    return {"shared": shared, "set-up": setup, "evaluations": spent["evaluations"],
            "derivatives": spent["derivatives"], "solver": total - setup - used,
            "total": total, "count": spent["count"]}  # fmt: skip


def time_to(trace: list, target: float) -> float | None:
    """The first iterate's time within ``OBJECTIVE_TOLERANCE`` of ``target``, feasible."""
    for seconds, value, violation in trace:
        if value <= target * (1 + OBJECTIVE_TOLERANCE) and violation <= FEASIBILITY:
            return seconds
    return None


def best_feasible(trace: list) -> float:
    """The lowest objective of the trace's iterates that meet every constraint."""
    return min((value for _, value, violation in trace if violation <= FEASIBILITY),
               default=np.inf)  # fmt: skip


def median_times(runs: list[Run], target: float) -> tuple[float | None, float | None]:
    """The medians over the repeats of the time to ``target`` without (a) and with (b) the
    shared construction; None where a repeat never got there."""
    reached = [time_to(run.trace, target) for run in runs]
    if None in reached:
        return None, None
    with_shared = [t + run.shared for t, run in zip(reached, runs, strict=True)]
    return statistics.median(reached), statistics.median(with_shared)


def cells(mine: tuple, slsqp: tuple) -> list[str]:
    """``(a)``, its ratio, ``(b)``, its ratio: SLSQP's time over ``mine``."""
    out = []
    for own, theirs in zip(mine, slsqp, strict=True):
        out.append("not reached" if own is None else f"{own:.3f}")
        out.append(f"{theirs / own:.2f}" if own and theirs else "")
    return out


def time_calls(label: str, make) -> None:
    """The ``--calls`` rows of one start (module docstring)."""
    import casadi

    nlp = make().program()[0]
    y = np.zeros(nlp.y.shape[0])
    reverse = casadi.Function(
        "reverse",
        [nlp.y],
        [nlp.f, casadi.gradient(nlp.f, nlp.y), nlp.g, casadi.jacobian(nlp.g, nlp.y)],
    )
    shifted = np.tile(y[:, None], (1, 2 * y.size))
    calls = {
        "derivatives": lambda: nlp.derivatives(y),
        "reverse sweep": lambda: reverse(y),
        "values": lambda: nlp.values(y),
        "rows' Jacobian x12": lambda: nlp.row_jacobian(shifted),
    }
    spent: dict[str, list[float]] = {name: [] for name in calls}
    for _ in range(50):  # interleaved: a load change hits every function alike
        for name, call in calls.items():
            began = time.perf_counter()
            call()
            spent[name].append(time.perf_counter() - began)
    shared = np.asarray(nlp.derivatives(y)[1], dtype=float)
    swept = np.asarray(reverse(y)[1], dtype=float)
    agreement = np.abs(shared - swept).max() / np.abs(swept).max()
    times = ", ".join(f"{name} {statistics.median(t) * 1e3:.3f} ms" for name, t in spent.items())
    print(f"{label:26s} {times}; gradients agree to {agreement:.1e}")


def load() -> str:
    """The 1, 5 and 15 minute load averages."""
    return "load " + " ".join(f"{v:.1f}" for v in os.getloadavg())


HEADER = (f"{'study, start':26s} {'solver':26s} {'final [nm]':>10s} {'iter':>4s} "
          f"{'evals':>5s} {'derivs':>9s} {'shared [s]':>10s} {'own set-up':>10s} "
          f"{'to':>9s} {'(a) [s]':>11s} {'x':>5s} {'(b) [s]':>11s} {'x':>5s}")  # fmt: skip


def print_start(label: str, runs: dict[str, list[Run]]) -> list[tuple[str, float, float]]:
    """The table's rows for one start; ``(solver, final, whole solve seconds)`` each."""
    target = min(run.final for results in runs.values() for run in results)
    own = float(np.median([best_feasible(run.trace) for run in runs[SLSQP]]))
    targets = [("target", target, median_times(runs[SLSQP], target))]
    if targets[0][2][0] is None:
        targets.append(("SLSQP's", own, median_times(runs[SLSQP], own)))
    whole = []
    for name, results in runs.items():
        final = float(np.median([r.final for r in results]))
        median = {key: statistics.median(getattr(r, key) for r in results)
                  for key in ("iterations", "evals", "derivs", "shared")}  # fmt: skip
        derivs = f"{median['derivs']:.0f}"
        if results[0].hessians is not None:
            derivs += f"+{statistics.median(r.hessians for r in results):.0f}h"
        setup = results[0].own_setup
        setup = "" if setup is None else f"{statistics.median(r.own_setup for r in results):.3f}"
        for k, (which, value, slsqp) in enumerate(targets):
            row = cells(median_times(results, value), slsqp)
            head = (f"{label:26s} {name:26s} {final * 1e9:10.4f} {median['iterations']:4.0f} "
                    f"{median['evals']:5.0f} {derivs:>9s} {median['shared']:10.3f} "
                    f"{setup:>10s}") if k == 0 else " " * 107  # fmt: skip
            print(f"{head} {which:>9s} {row[0]:>11s} {row[1]:>5s} {row[2]:>11s} {row[3]:>5s}")
        if results[0].resolved is not None:
            print_resolve(results, targets)
        total = statistics.median(r.seconds + r.shared for r in results)
        whole.append((name, final, total))
    print(f"{'':26s} target {target * 1e9:.4f} nm (the best final objective), "
          f"SLSQP's best feasible {own * 1e9:.4f} nm")  # fmt: skip
    return whole


def print_resolve(results: list[Run], targets: list[tuple]) -> None:
    """The row of a second solve of the same problem (its solver object and Hessian kept
    from the first): its own set-up and (a), x against SLSQP's first solve."""
    setup = statistics.median(r.resolved[0] for r in results)
    again = [Run(r.shared, r.resolved[1], r.final, 0.0, None, 0, 0, 0, None) for r in results]
    for k, (which, value, slsqp) in enumerate(targets):
        row = cells(median_times(again, value), slsqp)
        name, own = ("  re-solve, same problem", f"{setup:10.3f}") if k == 0 else ("", "")
        print(f"{'':26s} {name:26s} {'':>31s} {'':>10s} {own:>10s} "
              f"{which:>9s} {row[0]:>11s} {row[1]:>5s} {row[2]:>11s} {row[3]:>5s}")  # fmt: skip


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=5, help="solves per solver (median)")
    parser.add_argument("--finite-differences", action="store_true", help="add SLSQP with FD")
    parser.add_argument("--profile", action="store_true", help="where each solve's time goes")
    parser.add_argument("--resolve", action="store_true", help="time the SQP's, IPOPT's 2nd solve")
    parser.add_argument("--calls", action="store_true", help="each compiled function's call cost")
    args = parser.parse_args()
    if args.calls:
        print(f"per call at the start, medians of 50 interleaved; {load()}")
        spec = parse_design_study(TomlDocument.read(EXAMPLES / STUDIES[0]), EXAMPLES / STUDIES[0])
        for label, make in study_problems(spec):
            time_calls(f"achromat, {label}", make)
    solvers = (SQP, IPOPT, SLSQP) + ((FD,) if args.finite_differences else ())
    print(f"{args.repeats} repeats, medians; (a) without, (b) with the shared derivative "
          f"construction; x: SLSQP's time over the solver's; {load()}")  # fmt: skip
    print(HEADER)
    whole: dict[str, dict[str, list]] = {}
    for file in STUDIES:
        print(f"{file[9:-5]}: {load()}")
        spec = parse_design_study(TomlDocument.read(EXAMPLES / file), EXAMPLES / file)
        for label, make in study_problems(spec):
            runs = {name: [] for name in solvers}
            for _ in range(args.repeats):
                for name in solvers:  # interleaved: a load change hits every solver alike
                    runs[name].append(run_once(name, spec, make, args.resolve))
            for name, final, total in print_start(f"{file[9:-5]}, {label}", runs):
                whole.setdefault(file, {n: [] for n in solvers})[name].append((final, total))
    if args.profile:
        print("where each solve's time goes (one solve each, seconds; count: calls evaluating the "
              "objective; total: the solver's call, shared excluded):")  # fmt: skip
        keys = ("shared", "set-up", "evaluations", "derivatives", "solver", "total")
        print(
            f"{'study, start':26s} {'solver':26s} "
            + " ".join(f"{k[:7]:>7s}" for k in keys)
            + f" {'count':>6s}"
        )
        for file in STUDIES:
            spec = parse_design_study(TomlDocument.read(EXAMPLES / file), EXAMPLES / file)
            for label, make in study_problems(spec):
                for name in solvers[:3]:
                    share = profile_once(name, spec, make)
                    print(f"{file[9:-5] + ', ' + label:26s} {name:26s} "
                          + " ".join(f"{share[k]:7.3f}" for k in keys)
                          + f" {share['count']:6d}")  # fmt: skip
    # A study's answer is its best start: each solver's best over them, the time of all its
    # solves (the study solves every start), shared construction included.
    print("each study whole (every start solved, the best kept; median solves, shared included):")
    for file, by_solver in whole.items():
        for name, rows in by_solver.items():
            best = min(final for final, _ in rows)
            seconds = sum(t for _, t in rows)
            print(f"  {file[9:-5]:10s} {name:26s} best {best * 1e9:.4f} nm in {seconds:.3f} s")
    print(f"end: {load()}")


if __name__ == "__main__":
    main()
