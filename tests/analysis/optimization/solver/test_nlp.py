"""The solver's process-level helpers (tiwfs.analysis.optimization.solver.nlp)."""

import os
import subprocess
import sys

CODE = (
    "import sys; from tiwfs.analysis.optimization.solver.nlp import _quiet_stdout\n"
    "with _quiet_stdout():\n"
    "    pass\n"
    "sys.stderr.write('built')\n"
)


def test_quieting_the_banner_works_in_a_process_without_standard_output():
    # A daemon may run with file descriptor 1 closed (sys.stdout None, os.dup(1) raising):
    # the study failed before its solver was built; now the output is left as it is.
    closed = subprocess.run(
        [sys.executable, "-c", CODE],
        stdout=None,
        stderr=subprocess.PIPE,
        text=True,
        preexec_fn=lambda: os.close(1),
    )
    assert closed.returncode == 0, closed.stderr
    assert closed.stderr.endswith("built")


def test_a_re_solve_reuses_the_kept_solver_and_reports_its_own_iterates(monkeypatch):
    """A second solve of one problem builds no solver object again (casadi's ``nlpsol``
    for IPOPT and the SQP's ``conic`` called once per method and options), reaches the same
    analytic optimum, and its ``progress`` sees its own iterations (the kept solver is
    pointed at the new one); other options build another solver."""
    import casadi
    import numpy as np
    from disc_problem import disc_projection_problem

    built = []
    nlpsol, conic = casadi.nlpsol, casadi.conic
    monkeypatch.setattr(casadi, "nlpsol", lambda *a: built.append(a[1]) or nlpsol(*a))
    monkeypatch.setattr(casadi, "conic", lambda *a: built.append("conic") or conic(*a))
    problem = disc_projection_problem()
    optimum = np.array([1.0, 2.0]) / np.sqrt(5.0)
    for method in ("sqp", "ipopt"):
        seen: list[list] = [[], []]
        for run in seen:
            outcome = problem.solve(method=method, progress=lambda k, f, v, run=run: run.append(k))
            final = [outcome.variables[k]["final"] for k in "xy"]
            np.testing.assert_allclose(final, optimum, atol=1e-6)
            assert len(run) >= outcome.iterations >= 1
            assert 0.0 <= outcome.extra["setup_seconds"] <= outcome.seconds
        assert seen[0] == seen[1]  # each solve's progress got its own, identical, iterates
    assert built == ["conic", "ipopt"]
    problem.solve(method="sqp", tolerance=1e-8)
    assert built == ["conic", "ipopt", "conic"]


def test_the_values_at_a_point_whose_derivatives_were_asked_come_from_that_call():
    """scipy's ``f`` and ``g`` at a point where ``grad_f`` was asked are the derivative
    call's (no values function is compiled for them); elsewhere the values function's,
    equal to the derivative function's ``f`` and ``g``."""
    import numpy as np
    from disc_problem import disc_projection_problem

    nlp = disc_projection_problem().program()[0]
    functions = nlp.functions()
    y = np.array([0.3, -0.1])
    gradient = functions["grad_f"](y)
    f, g = functions["f"](y), functions["g"](y)
    assert "values" not in vars(nlp)  # the cached_property was never asked
    z = y + 0.05
    f_z, g_z = functions["f"](z), functions["g"](z)
    assert "values" in vars(nlp)
    exact = [np.asarray(v, dtype=float) for v in nlp.derivatives(z)]
    np.testing.assert_allclose([f_z.item(), *g_z.ravel()], [exact[0].item(), *exact[2].ravel()])
    np.testing.assert_allclose(gradient, np.asarray(nlp.derivatives(y)[1], dtype=float))
    assert np.isfinite(f).all() and np.isfinite(g).all()
