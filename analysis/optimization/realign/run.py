"""``tiwfs optimize`` for ``kind = "realign"`` (:func:`run_study`): every trial's loop
(:func:`~tiwfs.analysis.optimization.realign.solve.realign`), the realigned design and the
report."""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

from tiwfs.analysis.optimization.realign.measurement import BEFORE_FRAME, residual_wfe
from tiwfs.analysis.optimization.realign.report import write_realign_report
from tiwfs.analysis.optimization.realign.solve import Realigner, realign
from tiwfs.analysis.optimization.realign.study import load_realign_study
from tiwfs.analysis.optimization.solver.perturbation import perturbation_text
from tiwfs.configurations.compensators import compensate
from tiwfs.optics.io.atomic_files import write_text_atomically

#: The comment over the realigned design's ``[perturbation]`` table.
REALIGNED = "The realigned instrument: the misalignment plus the commanded M2 motions."


def run_study(study, study_path: Path, out_dir: Path, *, compare: str | None, progress):
    """``tiwfs optimize`` for ``kind = "realign"``: every trial's loop; trial 0's solve is
    the outcome's headline, each trial's residual a constraint (``<= 2 x`` the sensor's own
    error); writes ``design.toml`` (trial 0 realigned) and ``report.html``.

    ``study`` is the parsed study (a ``TomlDocument`` or its data); a true ``progress``
    prints one line per pass.
    """
    parsed = load_realign_study(study, Path(study_path))
    nominal, names = parsed.nominal, tuple(parsed.scales)
    realigner = Realigner(nominal, parsed.scales)
    say = print if progress else None
    trials = []
    for k, perturbation in enumerate(parsed.perturbations):
        if say:
            say(f"trial {k}: " + ", ".join(f"{n} {v:.3g}" for n, v in perturbation.items()))
        before = residual_wfe(nominal.perturbed(**perturbation))
        steps = realign(nominal, perturbation, parsed.sensor, realigner, parsed.passes, say)
        trials.append({"perturbation": perturbation, "before": before, "steps": steps})
    first = trials[0]
    outcome = first["steps"][0].outcome
    bound = 2 * parsed.sensor_error
    constraints = {
        f"residual_wfe_trial_{k}": {
            "value": t["steps"][-1].residual,
            "bound": bound,
            "kind": "<=",
            "satisfied": bool(t["steps"][-1].residual <= bound),
        }
        for k, t in enumerate(trials)
    }
    variables = {name: {**outcome.variables[name], "initial": 0.0,
                        "final": float(first["steps"][-1].command[i])}
                 for i, name in enumerate(names)}  # fmt: skip
    scipy = None
    if compare:
        scipy = realigner.problem(first["steps"][0].measured).solve_scipy()
    result = replace(
        outcome, objective_initial=first["before"], objective_final=first["steps"][-1].residual,
        iterations=sum(s.outcome.iterations for s in first["steps"]),
        seconds=sum(s.outcome.seconds for s in first["steps"]),
        solver_status=first["steps"][-1].outcome.solver_status, variables=variables,
        constraints=constraints, scipy=scipy,
        extra={"objective_name": "residual_wfe", "objective_unit": "m",
               "sensor_error": parsed.sensor_error, "trials": [_trial_json(t) for t in trials],
               # What scipy's block compares with: the first pass's misfit (nm^2).
               "first_pass_misfit": outcome.objective_final},
    )  # fmt: skip
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    # As the instrument would leave it: re-pointed and delay re-zeroed after the last motion.
    final = compensate(first["steps"][-1].layout, BEFORE_FRAME)
    write_text_atomically(out / "design.toml", parsed.design_text.rstrip("\n") + "\n"
                          + perturbation_text(nominal, final.perturbation, REALIGNED))  # fmt: skip
    write_realign_report(out, parsed, trials, result)
    return result


def _trial_json(trial: dict) -> dict:
    return {
        "perturbation": trial["perturbation"],
        "residual_before": trial["before"],
        "passes": [{"measured_z4_z7_z8": s.measured.tolist(), "command": s.command.tolist(),
                    "residual": s.residual, "solver_status": s.outcome.solver_status,
                    "iterations": s.outcome.iterations} for s in trial["steps"]],
    }  # fmt: skip
