"""Problem 3 of issue 12: realigning the Fizeau layout's M2 from the sensor's own measurement.

The loop an instrument would run, in simulation:

1. **Measure** (:class:`Sensor`): the misaligned layout, re-pointed and delay-re-zeroed by
   its own actuators (:func:`tiwfs.configurations.compensators.compensate`: without the
   re-pointing, the reference image lands beside the main one and its tilt reads as coma),
   is traced, the frame simulated as ``tiwfs simulate DESIGN.toml`` does (the forward model
   on the traced pupil), retrieved from the frame and its geometry alone
   (:meth:`~tiwfs.optics.retrieval.retriever.Retriever.for_frame`), and Zernike terms are fitted to
   the retrieved map over its mask.
2. **Solve** (:class:`Realigner`): the M2 motions ``p`` whose traced main-arm terms equal the
   measured ones, ``min sum_j (Z_j(p) - z_j)^2 + lambda sum_k (p_k / s_k)^2``, by IPOPT with
   the exact Jacobian of the symbolic trace
   (:func:`~tiwfs.analysis.optimization.models.layout_arm`).
   Only the terms M2 makes on axis are nulled (focus and coma, Noll 4, 7, 8); decenter and
   tilt make the same coma (the coma-free pivot), so the small ``lambda`` picks the smallest
   motions in units of the tolerances ``s``.
3. **Apply** ``-p`` and measure again, a few times (closed loop).

The residual is the traced main arm's RMS WFE (piston and tilt removed) after the last
correction: the truth, used only to judge.  :func:`run_study` is the ``kind = "realign"``
entry of ``tiwfs optimize`` (its study file is read by
:mod:`tiwfs.analysis.optimization.realign_study`).
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np

from tiwfs.configurations.compensators import compensate
from tiwfs.configurations.layout import Layout
from tiwfs.optics.io.atomic_files import write_text_atomically
from tiwfs.optics.propagation.forward import ForwardModel
from tiwfs.optics.pupil import zernike
from tiwfs.optics.pupil.grid import PupilGrid
from tiwfs.optics.pupil.sampling import Sampling
from tiwfs.optics.raytrace.paraxial import first_order
from tiwfs.optics.retrieval.retriever import Retrieval, Retriever

#: The M2 motions the loop commands (the Fizeau registry's names).
M2_MOTIONS = ("m2_decenter_x", "m2_decenter_y", "m2_tilt_x", "m2_tilt_y", "m2_despace")
#: Noll terms nulled: focus and coma, what M2's motions make on axis to first order.
NULLED = (4, 7, 8)
#: Noll terms fitted to the retrieved map (fitted together: the obscured pupil's modes are
#: not orthogonal).
FITTED = tuple(range(1, 12))
#: The instrument's own actuators run before each frame.
BEFORE_FRAME = ("pointing", "delay")


@dataclass(frozen=True)
class Measurement:
    """One frame's retrieval and the Zernike terms fitted to it (metres, Noll ``FITTED``)."""

    retrieval: Retrieval
    terms: np.ndarray

    def nulled(self, js: Sequence[int] = NULLED) -> np.ndarray:
        """The terms of ``js``."""
        return np.array([self.terms[FITTED.index(j)] for j in js])


@dataclass(frozen=True)
class Sensor:
    """The wavefront sensor as ``tiwfs simulate`` + ``tiwfs retrieve`` run it on a design.

    Parameters
    ----------
    n : int
        Frame size.
    pupil_samples : float
        Pupil pixels across ``2R``.
    method : str
        Retrieval method (``plain`` or ``deconvolve``: one frame).
    """

    n: int = 512
    pupil_samples: float = 64.0
    method: str = "plain"

    def measure(self, layout: Layout) -> Measurement:
        """Re-point and re-zero ``layout`` (its actuators), make its frame, retrieve it from
        the frame alone and fit the Zernike terms over the retrieved mask."""
        layout = compensate(layout, BEFORE_FRAME)
        arms = layout.arms
        radius = arms.geometry.pupil_radius
        grid = PupilGrid.from_samples(self.n, 2 * radius, self.pupil_samples)
        focal = first_order(arms.main, arms.wavelength).efl
        sampling = Sampling.from_pupil_pixel(self.n, arms.wavelength, focal, grid.pixel)
        model = ForwardModel(sampling)
        frame = model.frames(arms.pupil(self.n, grid.pixel), None, None,
                             layout.telescope.support)[0]  # fmt: skip
        retrieval = Retriever.for_frame(frame, self.method).retrieve(frame)
        x, y = np.meshgrid(retrieval.x, retrieval.y)
        terms = zernike.fit(retrieval.wfe, retrieval.mask, x, y, radius, FITTED)
        return Measurement(retrieval, terms)


def residual_wfe(layout: Layout) -> float:
    """The traced main arm's RMS WFE, piston and tilt removed, metres (the truth)."""
    return float(layout.summary()["main"]["rms_wfe_tilt_removed"])


class Realigner:
    """The M2 motions that reproduce measured terms, by IPOPT on the symbolic trace.

    Parameters
    ----------
    nominal : Layout
        The aligned design (the model is traced about it).
    scales : mapping of str to float
        Each motion's scale (SI): its 3-sigma tolerance; the bounds are ``+-bound`` scales.
    nulled : sequence of int
        Noll terms matched.
    regularization : float
        ``lambda``, in nm^2 per scale^2.
    bound : float
        Bounds of each motion, in scales.
    n : int
        Pupil grid of the symbolic trace.
    """

    def __init__(
        self,
        nominal: Layout,
        scales: Mapping[str, float],
        nulled: Sequence[int] = NULLED,
        regularization: float = 1e-2,
        bound: float = 4.0,
        n: int = 24,
    ) -> None:
        from tiwfs.analysis.optimization.models import layout_arm

        self.names = tuple(scales)
        self.scales = np.array([scales[k] for k in self.names])
        self.nulled = tuple(nulled)
        self.regularization = regularization
        self.bound = bound
        self.arm = layout_arm(nominal, "main", self.names, n=n)
        self.terms = self.arm.zernike_function(self.nulled)

    def problem(self, measured: np.ndarray):
        """The IPOPT problem for one measurement (a ``DesignProblem``)."""
        import casadi

        from tiwfs.analysis.optimization.problem import DesignProblem, Variable

        design = DesignProblem([Variable(k, 0.0, -self.bound * s, self.bound * s, unit)
                                for k, s, unit in zip(self.names, self.scales, self._units(),
                                                      strict=True)])  # fmt: skip
        misfit = (self.terms(design.p) - np.reshape(measured, (-1, 1))) / 1e-9
        penalty = casadi.sumsqr(design.p / self.scales)
        design.minimize(casadi.sumsqr(misfit) + self.regularization * penalty, "misfit", "nm^2")
        return design

    def _units(self) -> list[str]:
        return ["rad" if "tilt" in name else "m" for name in self.names]

    def estimate(self, measured: np.ndarray):
        """The motions (SI, in :attr:`names` order) whose terms match ``measured``, and the
        solve's ``OptimizationOutcome``."""
        # The objective is relative to its value at zero motion; below 1e-6 of it the
        # iterates only move in the last digits (1e-9 runs to the iteration limit there).
        outcome = self.problem(measured).solve(tolerance=1e-6, max_iterations=100)
        return np.array([outcome.variables[k]["final"] for k in self.names]), outcome


@dataclass
class Step:
    """One pass of the loop: what was measured, commanded and left (``layout``: the
    instrument after the command, whose traced WFE is ``residual``)."""

    measured: np.ndarray
    command: np.ndarray
    residual: float
    outcome: object
    measurement: Measurement = field(repr=False)
    layout: Layout = field(repr=False)


def realign(
    nominal: Layout,
    perturbation: Mapping[str, float],
    sensor: Sensor,
    realigner: Realigner,
    iterations: int = 3,
    progress: Callable[[str], None] | None = None,
) -> list[Step]:
    """Measure, solve and apply ``iterations`` times, from ``nominal.perturbed(**perturbation)``.

    Returns one :class:`Step` per pass; ``command`` is the total M2 motion commanded so far
    (SI, :attr:`Realigner.names` order) and ``residual`` the traced WFE after it.
    """
    command = np.zeros(len(realigner.names))
    current = corrected(nominal, perturbation, realigner.names, command)
    steps = []
    for k in range(iterations):
        measurement = sensor.measure(current)
        measured = measurement.nulled(realigner.nulled)
        estimate, outcome = realigner.estimate(measured)
        command = command - estimate
        # The next pass measures the instrument this one leaves.
        current = corrected(nominal, perturbation, realigner.names, command)
        steps.append(Step(measured, command.copy(), residual_wfe(current), outcome, measurement,
                          current))  # fmt: skip
        if progress is not None:
            progress(f"pass {k + 1}: measured |Z4, Z7, Z8| {np.linalg.norm(measured) * 1e9:.3f}"
                     f" nm, residual WFE {steps[-1].residual * 1e9:.3f} nm RMS "
                     f"({outcome.solver_status}, {outcome.iterations} iterations)")  # fmt: skip
    return steps


def corrected(
    nominal: Layout, perturbation: Mapping[str, float], names: Sequence[str], command
) -> Layout:
    """The perturbed layout with ``command`` (SI, ``names`` order) added to its M2."""
    values = dict(perturbation)
    for name, value in zip(names, command, strict=True):
        values[name] = values.get(name, 0.0) + float(value)
    return nominal.perturbed(**values)


#: The comment over the realigned design's ``[perturbation]`` table.
REALIGNED = "The realigned instrument: the misalignment plus the commanded M2 motions."


def run_study(study, study_path: Path, out_dir: Path, *, compare: str | None, progress):
    """``tiwfs optimize`` for ``kind = "realign"``: every trial's loop; trial 0's solve is
    the outcome's headline, each trial's residual a constraint (``<= 2 x`` the sensor's own
    error); writes ``design.toml`` (trial 0 realigned) and ``report.html``.

    ``study`` is the parsed study (a ``TomlDocument`` or its data); a true ``progress``
    prints one line per pass.
    """
    from tiwfs.analysis.optimization.layout_design import perturbation_text
    from tiwfs.analysis.optimization.realign_report import write_realign_report
    from tiwfs.analysis.optimization.realign_study import load_realign_study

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
