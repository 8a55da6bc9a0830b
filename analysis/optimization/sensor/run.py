"""``tiwfs optimize`` for ``kind = "sensor"`` (:func:`run_study`): fit the laws, optimise,
check with the Fourier engine, write the design and the report."""

from __future__ import annotations

import time
from dataclasses import replace
from pathlib import Path

from tiwfs.analysis.execution.executors import use_one_blas_thread
from tiwfs.analysis.optimization.sensor.laws import fit_laws
from tiwfs.analysis.optimization.sensor.report import write_sensor_report
from tiwfs.analysis.optimization.sensor.solve import (
    acceptance,
    breakdown,
    delay_check,
    design_text,
    problem,
    solve_with_delay_refit,
    verify,
)
from tiwfs.analysis.optimization.sensor.study import load_sensor_study
from tiwfs.optics.io.atomic_files import write_text_atomically


def run_study(study, study_path: Path, out_dir: Path, *, compare: str | None, progress):
    """``tiwfs optimize`` for ``kind = "sensor"``: fit the laws, optimise, verify with the
    Fourier engine, write ``design.toml`` and ``report.html``; the outcome's ``extra`` holds
    the laws, the check and its acceptance.

    ``study`` is the parsed study (a ``TomlDocument`` or its data); ``progress`` a callable
    ``(iteration, objective, violation)`` or a bool (print this module's lines or not).
    """
    started = time.perf_counter()
    # The engine's broadband frames are matrix Fourier transforms (512 x 145 x 512 products):
    # a two-thread BLAS wakes its threads for each and ran them 2 to 3 times slower than one
    # thread on the shared 2-core machine (measured), with the same products.
    use_one_blas_thread()
    parsed = load_sensor_study(study, Path(study_path))
    conditions = parsed.conditions
    say = print if progress else None
    if say:
        say(f"fitting the error laws to Fourier-engine sweeps ({parsed.name})")
    laws = fit_laws(conditions, parsed.sweep, parsed.seed)
    # tiwfs optimize passes its per-iteration printer; True asks for this module's own.
    iteration = progress if callable(progress) else (
        (lambda i, f, v: say(f"iteration {i:3d}: total {f * 1e9:.4f} nm, violation {v:.2e}"))
        if say else None)  # fmt: skip
    if say and conditions.delay:
        say("solving, the delay's share refitted by the Fourier engine at the optimum")
    laws, outcome, point = solve_with_delay_refit(
        laws, conditions, parsed.bounds, parsed.max_iterations, iteration
    )
    design = problem(laws, conditions, parsed.bounds)
    scipy = design.solve_scipy(max_iterations=parsed.max_iterations) if compare else None
    if say:
        say(f"checking with the Fourier engine at the optimum and +-{parsed.step:.0%}")
    seeds = [parsed.seed * 1000 + 500 + k for k in range(parsed.verify_seeds)]
    rows = verify(conditions, laws, point, seeds, parsed.step)
    check = acceptance(rows, parsed.tolerance)
    delays = delay_check(conditions, laws, point, seeds) if conditions.delay else []
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    text = design_text(parsed.design_path.read_text(), {
        "baseline": f"{point.b * conditions.radius:.9g} m",
        "reference_diameter": f"{2 * point.rho * conditions.radius:.9g} m",
    })  # fmt: skip
    write_text_atomically(out / "design.toml", text)
    extra = {
        **outcome.extra,
        "laws": laws.numbers(),
        "breakdown": breakdown(laws, conditions, point),
        "verification": rows,
        "delay_check": delays,
        "acceptance": check,
        "bandwidth_fraction": point.f,
        # The whole command: the sweeps and the engine's check dominate; the solve is
        # ``seconds``.
        "total_seconds": time.perf_counter() - started,
    }
    result = replace(outcome, scipy=scipy, extra=extra)
    write_sensor_report(out, parsed, laws, result, rows, check)
    return result
