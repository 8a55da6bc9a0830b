"""The terminal summary of an outcome says what it measured: a constraint met only within the
solver's tolerance says so, the whole run's time stands beside the solve's."""

from tiwfs.analysis.optimization.solver.outcome import OptimizationOutcome


def _outcome(value: float, kind: str, bound: float, satisfied: bool, **extra):
    return OptimizationOutcome(
        objective_initial=1.0, objective_final=0.5, iterations=7, seconds=0.02,
        solver_status="solved", variables={},
        constraints={"lobe_separation": {"value": value, "bound": bound, "kind": kind,
                                         "satisfied": satisfied}},
        extra=extra,
    )  # fmt: skip


def test_a_bound_met_within_the_tolerance_only_is_said_so():
    lines = _outcome(-9.8e-9, ">=", 0.0, True).summary_lines()
    assert lines[-1].endswith("ok (at its bound, within the solver's tolerance)")
    assert _outcome(1e-3, ">=", 0.0, True).summary_lines()[-1].endswith(" ok")
    assert _outcome(-1e-3, ">=", 0.0, False).summary_lines()[-1].endswith("VIOLATED")
    assert _outcome(2.0, "<=", 1.0, False).summary_lines()[-1].endswith("VIOLATED")


def test_the_whole_runs_time_is_printed_beside_the_solves():
    assert _outcome(1.0, ">=", 0.0, True, total_seconds=51.3).summary_lines()[0] == (
        "status: solved after 7 iterations, 0.02 s (the whole run 51.3 s)"
    )
    assert "whole run" not in _outcome(1.0, ">=", 0.0, True).summary_lines()[0]
