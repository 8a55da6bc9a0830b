"""Time to the same objective on problem 1: IPOPT and SLSQP given the same exact derivatives,
and SLSQP with finite differences.

The shipped study (``analysis/examples/optimize_achromat.toml``: the achromatic reference
lens with its instrument constraints) is solved for each glass pair from the same start, on
the same scaled program (``solver/nlp.py``: the same variables and their scaling, bounds,
constraint rows and objective, the mean square WFE over its start value), by:

* IPOPT through casadi, exact first derivatives, a Gauss-Newton Hessian of the mean square
  (what ``tiwfs optimize`` does);
* scipy SLSQP with the exact derivatives of the same program (``DesignProblem.solve_scipy(
  exact=True)``: the objective's gradient and the constraints' Jacobian IPOPT calls, BFGS for
  the rest);
* scipy SLSQP with finite differences of the same compiled casadi values;
* scipy SLSQP with finite differences of the numpy engine (the ``--compare scipy`` run: how
  one optimises without the layer).

The target is the best final objective of the four; each solver's *time to objective* is the
wall time of its first iterate within 0.1 % of it with every constraint met (to 1e-6 of its
bound), read from its iterates' trace (IPOPT's per-iteration callback, scipy's
``callback``), the program's set-up (its symbolic derivatives, IPOPT's or scipy's compiled
functions) included; a solver that never gets there is shown so, with its final objective.
``set-up [s]`` is the time to IPOPT's first iterate (nothing solved yet).  Each
solve is repeated (``--repeats``, interleaved: IPOPT, SLSQP exact, ... again) and the median
time shown.  Timings depend on the machine and its load; the ratios are against IPOPT in the
same run.

    python benchmarks/bench_optimize.py [--repeats 3]
"""

from __future__ import annotations

import argparse
import statistics
import time
from pathlib import Path

import numpy as np

from tiwfs.analysis.optimization.design import reference_lens, solve
from tiwfs.analysis.optimization.design.instrument import instrument_functions
from tiwfs.analysis.optimization.design.study import HESSIANS, parse_design_study
from tiwfs.configurations.design_file import load_design
from tiwfs.optics.io.toml_input import TomlDocument
from tiwfs.optics.raytrace.paraxial import first_order

STUDY = Path(__file__).resolve().parents[1] / "analysis/examples/optimize_achromat.toml"
#: Within this fraction of the target objective, and constraints met to this of their bound.
OBJECTIVE_TOLERANCE, FEASIBILITY = 1e-3, 1e-6
SOLVERS = (
    "IPOPT, exact derivatives",
    "SLSQP, exact derivatives",
    "SLSQP, FD of casadi values",
    "SLSQP, FD of the numpy engine",
)


def run_once(name: str, spec, model, focal, layout) -> tuple[list, float, float, int]:
    """One solve: its trace ``[(seconds, objective, violation)]``, final objective, seconds
    and iterations."""
    problem = reference_lens.lens_problem(spec, model, focal, layout)
    objective = problem.function(problem.objective)
    if name.startswith("IPOPT"):
        trace, started = [], time.perf_counter()

        def progress(iteration: int, value: float, violation: float) -> None:
            trace.append((time.perf_counter() - started, value, violation))

        outcome = problem.solve(max_iterations=spec.max_iterations, tolerance=spec.tolerance,
                                progress=progress, options=HESSIANS[spec.hessian])  # fmt: skip
        return trace, outcome.objective_final, outcome.seconds, outcome.iterations
    numeric, exact = None, name == "SLSQP, exact derivatives"
    if name.endswith("numpy engine"):
        numeric = solve.numeric_functions(spec, model) | instrument_functions(
            model, *reference_lens.instrument_arguments(spec, layout)
        )
    iterates: list = []
    result = problem.solve_scipy(max_iterations=spec.max_iterations, numeric=numeric,
                                 exact=exact, trace=iterates)  # fmt: skip
    compiled = {id(c.expression): problem.function(c.expression) for c in problem.constraints}

    def violation(p: np.ndarray) -> float:
        return problem._violation(lambda e: compiled[id(e)](p).ravel()[0])

    trace = [(s, float(objective(p).ravel()[0]), violation(p)) for s, p in iterates]
    return trace, result["objective_final"], result["seconds"], result["iterations"]


def time_to(trace: list, target: float) -> float | None:
    """The first iterate's time within ``OBJECTIVE_TOLERANCE`` of ``target``, feasible."""
    for seconds, value, violation in trace:
        if value <= target * (1 + OBJECTIVE_TOLERANCE) and violation <= FEASIBILITY:
            return seconds
    return None


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=3, help="solves per solver (median)")
    args = parser.parse_args()
    spec = parse_design_study(TomlDocument.read(STUDY), STUDY)
    layout = load_design(spec.design_path)
    focal = first_order(layout.arms.main, layout.wavelength).efl
    print(f"{'glass pair':16s} {'solver':30s} {'final [nm]':>10s} {'to 0.1 % [s]':>12s} "
          f"{'total [s]':>9s} {'iterations':>10s} {'set-up [s]':>10s} {'x IPOPT':>8s}")  # fmt: skip
    study_best: dict[str, list] = {name: [] for name in SOLVERS}
    for label, surfaces in reference_lens.candidates(spec, layout, focal):
        model, _ = reference_lens.build(spec, layout, surfaces, focal)
        runs = {name: [] for name in SOLVERS}
        for _ in range(args.repeats):
            for name in SOLVERS:  # interleaved: a load change hits every solver alike
                runs[name].append(run_once(name, spec, model, focal, layout))
        target = min(final for results in runs.values() for _, final, _, _ in results)
        reached = {name: [time_to(trace, target) for trace, *_ in results]
                   for name, results in runs.items()}  # fmt: skip
        reference = statistics.median(t for t in reached[SOLVERS[0]] if t is not None)
        for name in SOLVERS:
            times = [t for t in reached[name] if t is not None]
            final = np.median([f for _, f, _, _ in runs[name]])
            total = statistics.median(s for _, _, s, _ in runs[name])
            iterations = statistics.median(n for *_, n in runs[name])
            setup = (f"{statistics.median(trace[0][0] for trace, *_ in runs[name]):.3f}"
                     if name.startswith("IPOPT") else "")  # fmt: skip
            study_best[name].append((final, total))
            if len(times) < len(reached[name]):
                shown, ratio = "not reached", ""
            else:
                median = statistics.median(times)
                shown, ratio = f"{median:.3f}", f"{median / reference:.2f}"
            print(f"{label:16s} {name:30s} {final * 1e9:10.4f} {shown:>12s} {total:9.2f} "
                  f"{iterations:10.0f} {setup:>10s} {ratio:>8s}")  # fmt: skip
        print(f"{'':16s} target {target * 1e9:.4f} nm (the best final objective)")
    # The study's answer is its best glass pair: each solver's best over the pairs, the time
    # of all its solves (the study solves every pair).
    print("the study (every glass pair solved, the best kept):")
    for name in SOLVERS:
        best = min(final for final, _ in study_best[name])
        seconds = sum(t for _, t in study_best[name])
        print(f"  {name:30s} best {best * 1e9:.4f} nm in {seconds:.2f} s")


if __name__ == "__main__":
    main()
