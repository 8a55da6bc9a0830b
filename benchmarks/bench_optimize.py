"""IPOPT with exact derivatives against scipy.optimize with finite differences, on problem 1.

The shipped study (``analysis/examples/optimize_achromat.toml``, the achromatic reference
lens) is solved for its best glass pair three ways, in one run, from the same start:

* IPOPT through casadi: exact gradients, a Gauss-Newton Hessian of the RMS (what
  ``tiwfs optimize`` does);
* scipy SLSQP with finite-difference gradients of the numpy engine (the ``--compare scipy``
  run: how one optimises without the layer);
* scipy SLSQP with finite differences of the same compiled casadi functions (values only: the
  fastest evaluations scipy could be given).

Prints the objective reached, iterations, evaluations, wall time and the time ratios.
Timings depend on the machine and its load; rerun on your own hardware.

    python benchmarks/bench_optimize.py
"""

from __future__ import annotations

import time
from pathlib import Path

from tiwfs.analysis.optimization.design import reference_lens, solve
from tiwfs.analysis.optimization.design.study import parse_design_study
from tiwfs.configurations.design_file import load_design
from tiwfs.optics.io.toml_input import TomlDocument
from tiwfs.optics.raytrace.paraxial import first_order

STUDY = Path(__file__).resolve().parents[1] / "analysis/examples/optimize_achromat.toml"


def main() -> None:
    spec = parse_design_study(TomlDocument.read(STUDY), STUDY)
    layout = load_design(spec.design_path)
    focal = first_order(layout.arms.main, layout.wavelength).efl
    rows = []
    for label, surfaces in reference_lens.candidates(spec, layout, focal):
        model, problem = reference_lens.build(spec, layout, surfaces, focal)
        started = time.perf_counter()
        ours = solve.solve_ipopt(spec, problem)
        seconds = time.perf_counter() - started
        rows.append((label, "IPOPT, exact derivatives", ours.objective_final, ours.iterations,
                     "", seconds))  # fmt: skip
        for name, numeric in (
            ("SLSQP, FD of the numpy engine", solve.numeric_functions(spec, model)),
            ("SLSQP, FD of casadi values", None),
        ):
            again = solve.problem_on(spec, model, focal)
            scipy = again.solve_scipy(max_iterations=spec.max_iterations, numeric=numeric)
            rows.append((label, name, scipy["objective_final"], scipy["iterations"],
                         scipy["function_evaluations"], scipy["seconds"]))  # fmt: skip
    print(f"{'glass pair':16s} {'solver':32s} {'RMS [nm]':>9s} {'iter':>5s} {'evals':>6s} "
          f"{'s':>7s} {'s / IPOPT s':>11s}")  # fmt: skip
    for label, name, objective, iterations, evaluations, seconds in rows:
        reference = next(r[5] for r in rows if r[0] == label and r[1].startswith("IPOPT"))
        print(f"{label:16s} {name:32s} {objective * 1e9:9.4f} {iterations:5d} "
              f"{evaluations!s:>6s} {seconds:7.2f} {seconds / reference:11.2f}")  # fmt: skip


if __name__ == "__main__":
    main()
