"""Problem 2 of issue 12: the sensor configuration (``r / R``, ``B``, bandwidth) for a star.

The fitted laws of :mod:`tiwfs.analysis.optimization.sensor.laws` give the total error as a
smooth function of ``rho = r / R``, ``b = B / R`` and ``f = Delta lambda / lambda``;
:func:`problem` states its minimisation over the variables' bounds and
``B >= (3R + r)(1 + margin)``, the plain method's lobe separation (eq. 14), as a
:class:`~tiwfs.analysis.optimization.solver.problem.DesignProblem` (casadi's IPOPT, exact
derivatives of the laws).  :func:`verify` then asks the Fourier engine itself, at the optimum and
at ``1 +- step`` times each variable, with the star's photon noise (seeded), the band and the
residual delay.

Script use::

    conditions = Conditions(layout, settings, Star(5.0, "R", 1.0, 0.5), delay=1e-6)
    laws = fit_laws(conditions, Sweep(), seed=1)
    design = problem(laws, conditions, Bounds((0.04, 0.3), (3.1, 5.0), (0.005, 0.2)))
    outcome = design.solve()                       # an OptimizationOutcome
    rows = verify(conditions, laws, optimum_point(outcome, conditions), seeds=range(6))

:func:`~tiwfs.analysis.optimization.sensor.run.run_study` is the ``kind = "sensor"`` entry of
``tiwfs optimize`` (its study file is read by :mod:`tiwfs.analysis.optimization.sensor.study`).
"""

from __future__ import annotations

import math
import re
from collections.abc import Iterable
from dataclasses import dataclass, replace

import numpy as np

from tiwfs.analysis.optimization.sensor.laws import (
    TERMS,
    Conditions,
    Point,
    SensorLaws,
    fit_delay,
)
from tiwfs.analysis.optimization.solver.problem import DesignProblem, Variable


@dataclass(frozen=True)
class Bounds:
    """Bounds of ``rho``, ``b`` and ``f`` (dimensionless), and the lobe-separation margin."""

    rho: tuple[float, float]
    b: tuple[float, float]
    f: tuple[float, float]
    margin: float = 0.02

    def start(self) -> Point:
        """The initial guess: the geometric middle of each range, ``b`` raised to the lobe
        separation if needed."""
        rho, f = math.sqrt(self.rho[0] * self.rho[1]), math.sqrt(self.f[0] * self.f[1])
        b = max(math.sqrt(self.b[0] * self.b[1]), (3 + rho) * (1 + self.margin))
        return Point(rho, min(b, self.b[1]), f)


def problem(laws: SensorLaws, conditions: Conditions, bounds: Bounds, start: Point | None = None):
    """The design problem in the study's variables (``r / R``, ``B`` and the bandwidth, SI):
    minimise the modelled total error (m) subject to ``B >= (3R + r)(1 + margin)``.

    Returns a :class:`~tiwfs.analysis.optimization.solver.problem.DesignProblem`: its ``solve``
    (IPOPT, exact derivatives of the laws) and ``solve_scipy`` (finite differences) both
    give the optimisation's figures.
    """
    import casadi

    start = start or bounds.start()
    radius, wavelength = conditions.radius, conditions.wavelength
    variables = [
        Variable("reference_ratio", start.rho, *bounds.rho),
        Variable("baseline", start.b * radius, bounds.b[0] * radius, bounds.b[1] * radius, "m"),
        Variable("bandwidth", start.f * wavelength, bounds.f[0] * wavelength,
                 bounds.f[1] * wavelength, "m"),
    ]  # fmt: skip
    design = DesignProblem(variables)
    rho, b, f = design.p[0], design.p[1] / radius, design.p[2] / wavelength
    design.minimize(laws.total(conditions, rho, b, f, casadi), "total_error", "m")
    # In units of R: the constraint's bound is 0, so its tolerance is absolute in R.
    design.constrain("lobe_separation", b - (3 + rho) * (1 + bounds.margin), ">=", 0.0)
    return design


def refit_delay_at(conditions: Conditions, laws: SensorLaws, point: Point) -> SensorLaws:
    """The laws with the delay's signed share ``eta`` refitted at ``point`` (the optimum).

    The sweep fits ``eta`` away from the optimum (``r / R`` = 0.1, ``B / R`` of 3.4 and 4.5),
    and the sign that costs more is not the same everywhere: at the shipped study's optimum
    the engine finds ``+d`` worse where the sweep's fit says ``-d``.  Here the Fourier engine
    (noiseless) runs at ``point`` monochromatically, broadband, and broadband at ``+d`` and
    ``-d``, and :func:`~tiwfs.analysis.optimization.sensor.laws.fit_delay` takes the sign and
    the size there; the fit's residual at both signs is ``residuals["delay_at_optimum"]``.
    """
    if not conditions.delay:
        return laws
    base = {(point.rho, point.b): conditions.measure(replace(point, f=0.0), None, False)["rms"]}
    broadband = conditions.measure(point, None, False)["rms"]
    excess = np.array([broadband**2 - base[(point.rho, point.b)] ** 2])
    eta, residual = fit_delay(conditions, [point], base, excess)
    return replace(laws, eta=eta, residuals={**laws.residuals, "delay_at_optimum": residual})


def solve_with_delay_refit(laws, conditions, bounds, max_iterations, progress, rounds: int = 3):
    """Solve, refit the delay's share at the optimum (:func:`refit_delay_at`) and solve again
    from there until the worse sign stays (at most ``rounds`` refits).

    Returns
    -------
    laws, outcome, point
        The laws the last solve used, its outcome and optimum; ``outcome.extra["delay_refits"]``
        lists each refit's point and ``eta``.
    """
    outcome = problem(laws, conditions, bounds).solve(
        max_iterations=max_iterations, progress=progress
    )
    point, refits = optimum_point(outcome, conditions), []
    for _ in range(rounds if conditions.delay else 0):
        refitted = refit_delay_at(conditions, laws, point)
        refits.append({"rho": point.rho, "b": point.b, "f": point.f, "eta": refitted.eta})
        same = math.copysign(1, refitted.eta) == math.copysign(1, laws.eta)
        if same and abs(refitted.eta - laws.eta) <= 0.01 * abs(laws.eta):
            break  # the solve's laws hold at its optimum: their sign, their size to 1 %
        laws = refitted
        outcome = problem(laws, conditions, bounds, start=point).solve(
            max_iterations=max_iterations, progress=progress
        )
        point = optimum_point(outcome, conditions)
    outcome = replace(outcome, extra={**outcome.extra, "delay_refits": refits})
    return laws, outcome, point


def optimum_point(outcome, conditions: Conditions) -> Point:
    """The last iterate of ``outcome`` (an ``OptimizationOutcome``) as a :class:`Point`."""
    final = {name: v["final"] for name, v in outcome.variables.items()}
    return Point(
        final["reference_ratio"],
        final["baseline"] / conditions.radius,
        final["bandwidth"] / conditions.wavelength,
    )


def verify(
    conditions: Conditions,
    laws: SensorLaws,
    point: Point,
    seeds: Iterable[int],
    step: float = 0.2,
) -> list[dict]:
    """The Fourier engine at ``point`` and at ``1 +- step`` times each variable.

    Each point is simulated with its own photon count (star, ``r``, band), its band and the
    residual delay (with the sign the model finds worse), and retrieved from the frame alone;
    the error is the RMS over ``seeds`` (the same seeds at every point, so that the
    comparison is not blurred by draws).

    Returns
    -------
    list of dict
        ``label``, ``rho``, ``b``, ``f``, ``photons``, ``measured`` and ``modelled`` (m),
        the optimum first.
    """
    seeds = list(seeds)
    points = [("optimum", point)]
    for name, label in zip(("rho", "b", "f"), ("r/R", "B", "bandwidth"), strict=True):
        points += [(f"{label} {sign}{step:.0%}", point.scaled(name, 1 + s * step))
                   for sign, s in (("-", -1), ("+", 1))]  # fmt: skip
    rows = []
    # The model is the worse sign's: the engine is run at it.
    delay = laws.worse_delay(conditions)
    for label, at in points:
        photons = conditions.photons(at.rho, at.f)
        measured = conditions.measure(at, photons, True, seeds, delay=delay)
        rows.append({
            "label": label, "rho": at.rho, "b": at.b, "f": at.f, "photons": photons,
            "measured": measured["rms"], "visibility": measured["visibility"],
            "modelled": float(laws.total(conditions, at.rho, at.b, at.f)),
            "overlap": at.b <= 3 + at.rho,
        })  # fmt: skip
    return rows


def delay_check(
    conditions: Conditions, laws: SensorLaws, point: Point, seeds: Iterable[int]
) -> list[dict]:
    """The Fourier engine at ``point`` with the residual delay at ``+d``, ``0`` and ``-d``
    (the same photons and seeds), against the model at each: whether the model knows the
    delay's sign.

    Returns
    -------
    list of dict
        ``delay`` (m), ``measured`` and ``modelled`` (m), ``+d`` first.
    """
    seeds = list(seeds)
    photons = conditions.photons(point.rho, point.f)
    rows = []
    for sign in (1, 0, -1):
        at = replace(conditions, delay=conditions.delay * abs(sign))
        measured = conditions.measure(point, photons, True, seeds, delay=sign * conditions.delay)
        modelled = laws.total(at, point.rho, point.b, point.f, sign=sign or 1)
        rows.append({"delay": sign * conditions.delay, "measured": measured["rms"],
                     "modelled": float(modelled)})  # fmt: skip
    return rows


def acceptance(rows: list[dict], tolerance: float = 0.10) -> dict:
    """Whether the optimum's measured error is within ``tolerance`` of the best measured."""
    best = min(rows, key=lambda row: row["measured"])
    ratio = rows[0]["measured"] / best["measured"]
    return {"best": best["label"], "ratio": ratio, "tolerance": tolerance,
            "satisfied": bool(ratio <= 1 + tolerance)}  # fmt: skip


def breakdown(laws: SensorLaws, conditions: Conditions, point: Point) -> dict[str, float]:
    """Each modelled term at ``point`` (m) and the visibility."""
    terms = laws.terms(conditions, point.rho, point.b, point.f)
    return {name: float(terms[name]) for name in (*TERMS, "visibility")}


def model_grid(laws: SensorLaws, conditions: Conditions, point: Point, name: str, values):
    """The modelled total along one variable through ``point`` (for figures), metres."""
    out = []
    for value in np.asarray(values, dtype=float):
        at = Point(**{**point.__dict__, name: float(value)})
        out.append(float(laws.total(conditions, at.rho, at.b, at.f)))
    return np.array(out)


def design_text(text: str, values: dict[str, str]) -> str:
    """A design file's text with top-level keys set (``{"baseline": "0.8 m"}``), its
    comments and other keys kept; a key the file lacks is added after ``layout``."""
    lines = text.splitlines()
    top = next((i for i, line in enumerate(lines) if line.lstrip().startswith("[")), len(lines))
    for key, value in values.items():
        pattern = re.compile(rf"^\s*{re.escape(key)}\s*=")
        hit = next((i for i in range(top) if pattern.match(lines[i])), None)
        entry = f'{key} = "{value}"'
        if hit is None:
            at = next((i + 1 for i in range(top) if lines[i].startswith("layout")), 0)
            lines.insert(at, entry)
            top += 1
        else:
            lines[hit] = entry
    return "\n".join(lines) + "\n"
