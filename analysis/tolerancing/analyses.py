"""OpticStudio-style tolerancing with the wavefront sensor's accuracy as the criterion.

* Sensitivity: each tolerance alone at ``-value`` and ``+value`` (compensators solved), the
  criterion change from nominal, ranked; the RSS of the worst changes estimates the total.
* Inverse sensitivity: the tolerance value that alone uses a given share of an error budget
  (the criterion's allowed increase), by root finding.
* Monte Carlo: every tolerance drawn per trial from its distribution, compensators solved,
  the criterion evaluated; statistics, the CDF and the yield (share of trials within spec).

Distributions, for a tolerance ``+-v``: ``"uniform"`` on ``[-v, v]``; ``"normal"`` with
``sigma = v / sigmas`` (default ``sigmas = 2``, the tolerance is a 2-sigma value);
``"truncated"`` the same normal truncated at ``+-v``.  Draws come from the trial's own
generator (:func:`tiwfs.analysis.execution.seeding.trial_generator`), so a trial's values do
not depend on the executor.
"""

from __future__ import annotations

import hashlib
import json
import math
import multiprocessing
from collections.abc import Sequence
from dataclasses import asdict, dataclass, field

import numpy as np
from scipy.optimize import brentq

from tiwfs.analysis.tolerancing.criterion import Evaluator, Settings
from tiwfs.configurations.compensators import NAMES as COMPENSATORS
from tiwfs.configurations.compensators import LinearCompensators
from tiwfs.configurations.layout import Layout
from tiwfs.optics.raytrace.kernel import kernel_for_every_bundle

DISTRIBUTIONS = ("normal", "uniform", "truncated")
CRITERIA = ("rms", "ptv", "rms_sub", "ptv_sub")


@dataclass(frozen=True)
class Tolerance:
    """One toleranced degree of freedom, ``+-value`` (SI units of that degree of freedom)."""

    name: str
    value: float
    distribution: str = "normal"
    sigmas: float = 2.0

    def __post_init__(self) -> None:
        if not self.value > 0:
            raise ValueError(f"tolerance {self.name}: value must be > 0, got {self.value}")
        if self.distribution not in DISTRIBUTIONS:
            raise ValueError(
                f"tolerance {self.name}: distribution must be one of {DISTRIBUTIONS}, got "
                f"{self.distribution!r}"
            )
        if not self.sigmas > 0:
            raise ValueError(f"tolerance {self.name}: sigmas must be > 0, got {self.sigmas}")

    def draw(self, rng: np.random.Generator) -> float:
        """One random value of this tolerance."""
        if self.distribution == "uniform":
            return float(rng.uniform(-self.value, self.value))
        sigma = self.value / self.sigmas
        if self.distribution == "normal":
            return float(rng.normal(0.0, sigma))
        while True:  # truncated: rejection keeps the draw sequence deterministic per seed
            value = float(rng.normal(0.0, sigma))
            if abs(value) <= self.value:
                return value


@dataclass(frozen=True)
class Study:
    """What a tolerance run needs, picklable for worker processes.

    Parameters
    ----------
    layout : Layout
        Nominal design.
    settings : Settings
        Criterion settings.
    tolerances : sequence of Tolerance
    compensators : sequence of str
        Among ``"delay"``, ``"focus"``, ``"pointing"``.
    criterion : str
        Metric judged: ``"rms"``, ``"ptv"``, ``"rms_sub"`` or ``"ptv_sub"`` (metres).
    spec : float, optional
        Criterion limit for the yield, metres.
    budget : float, optional
        Allowed criterion increase over nominal for the inverse sensitivity, metres.
    trials : int
        Monte Carlo trials.
    seed : int
    """

    layout: Layout
    settings: Settings = field(default_factory=Settings)
    tolerances: tuple[Tolerance, ...] = ()
    compensators: tuple[str, ...] = ("delay",)
    criterion: str = "rms"
    spec: float | None = None
    budget: float | None = None
    trials: int = 100
    seed: int = 0

    def __post_init__(self) -> None:
        if self.criterion not in CRITERIA:
            raise ValueError(f"criterion must be one of {CRITERIA}, got {self.criterion!r}")
        if self.trials < 1:
            raise ValueError(f"trials must be >= 1, got {self.trials}")
        known = self.layout.degrees_of_freedom
        for tolerance in self.tolerances:
            if tolerance.name not in known:
                raise ValueError(
                    f"unknown tolerance {tolerance.name!r} for the {self.layout.KIND} layout; "
                    f"known: {', '.join(sorted(known))}"
                )
        unknown = sorted(set(self.compensators) - set(COMPENSATORS))
        if unknown:
            raise ValueError(f"unknown compensator(s) {unknown}; known: {', '.join(COMPENSATORS)}")

    @property
    def key(self) -> str:
        """A hash of everything that determines the trials' results (for resuming)."""
        description = {
            "layout": repr(self.layout),
            "settings": repr(self.settings),
            "tolerances": [asdict(t) for t in self.tolerances],
            "compensators": list(self.compensators),
            "criterion": self.criterion,
            "seed": self.seed,
        }
        return hashlib.sha256(json.dumps(description, sort_keys=True).encode()).hexdigest()


_EVALUATORS: dict[str, Evaluator] = {}


def evaluator_for(study: Study) -> Evaluator:
    """The study's evaluator, built once per process (workers reuse it across trials)."""
    key = repr(study.layout) + repr(study.settings)
    if key not in _EVALUATORS:
        _EVALUATORS.clear()
        # A worker of a parallel run shares the cores with its siblings: one FFT thread.
        workers = 1 if multiprocessing.parent_process() is not None else -1
        _EVALUATORS[key] = Evaluator(study.layout, study.settings, workers)
    return _EVALUATORS[key]


def _noise_generator(study: Study, stream: int) -> np.random.Generator | None:
    """Common random numbers: the same noise for every evaluation of one stream."""
    if study.settings.photons is None:
        return None
    return np.random.default_rng([study.seed, stream])


_COMPENSATORS: dict[str, LinearCompensators] = {}


def compensators_for(study: Study) -> LinearCompensators:
    """The study's linear compensator model, built once per process."""
    key = repr(study.layout) + repr(study.compensators)
    if key not in _COMPENSATORS:
        _COMPENSATORS.clear()
        _COMPENSATORS[key] = LinearCompensators(study.layout, study.compensators)
    return _COMPENSATORS[key]


def evaluate(study: Study, perturbation: dict[str, float], stream: int = 0) -> dict:
    """All metrics of the layout with ``perturbation`` applied and compensators solved.

    ``delay_in_range`` says whether the path actuator could zero the OPD between arms within
    its stroke (beyond it the setting stops at the end and the OPD remains).
    """
    # An evaluation traces a dozen small bundles (chief rays, the pupil maps): the compiled
    # kernel, loaded once per process, traces them to the same bits several times faster.
    with kernel_for_every_bundle():
        layout = compensators_for(study).apply(study.layout.perturbed(**perturbation))
        metrics = evaluator_for(study).evaluate(layout, _noise_generator(study, stream))
        if "delay" in study.compensators:
            metrics["delay_in_range"] = bool(layout.zeroing_setting()["in_range"])
    return metrics


def sensitivity(study: Study) -> dict:
    """Each tolerance at ``-value`` and ``+value``: criterion and change from nominal.

    Returns
    -------
    dict
        ``nominal`` (criterion, metres), ``rows`` (one per tolerance, ranked by the larger
        absolute change: ``name``, ``value``, ``minus``, ``plus``, ``change``) and ``rss``
        (nominal plus the root sum of squares of the changes: the estimated performance).
    """
    nominal = evaluate(study, {})[study.criterion]
    rows = []
    for tolerance in study.tolerances:
        minus = evaluate(study, {tolerance.name: -tolerance.value})[study.criterion]
        plus = evaluate(study, {tolerance.name: tolerance.value})[study.criterion]
        change = max(minus - nominal, plus - nominal, key=abs)
        rows.append({"name": tolerance.name, "value": tolerance.value, "minus": minus,
                     "plus": plus, "change": change})  # fmt: skip
    rows.sort(key=lambda row: -abs(row["change"]))
    rss = nominal + math.sqrt(sum(row["change"] ** 2 for row in rows))
    return {"nominal": nominal, "rows": rows, "rss": rss}


def inverse_sensitivity(study: Study, shares: Sequence[float] | None = None) -> dict:
    """Per tolerance, the value whose criterion change is its share of ``study.budget``.

    ``shares`` default to equal shares of the budget's square (an RSS budget):
    ``budget / sqrt(N)`` each.  Each root is bracketed by doubling from the study's value,
    on the larger of the ``+`` and ``-`` changes; a tolerance that 4096 times its study value
    cannot push to its share (a compensated one) gets ``inf``.
    """
    if study.budget is None or not study.budget > 0:
        raise ValueError(f"inverse sensitivity needs a budget > 0, got {study.budget}")
    count = len(study.tolerances)
    shares = [1 / math.sqrt(count)] * count if shares is None else list(shares)
    nominal = evaluate(study, {})[study.criterion]
    rows = []
    for tolerance, share in zip(study.tolerances, shares, strict=True):
        target = share * study.budget

        def excess(value: float, name: str = tolerance.name, goal: float = target) -> float:
            worst = max(
                evaluate(study, {name: sign * value})[study.criterion] for sign in (-1.0, 1.0)
            )
            return worst - nominal - goal

        high = tolerance.value
        for _ in range(12):
            if excess(high) > 0:
                value = brentq(excess, 0.0, high, rtol=1e-4, xtol=high * 1e-6)
                break
            high *= 2
        else:
            # 4096 times the study's value still spends less: insensitive or compensated.
            value = math.inf
        rows.append({"name": tolerance.name, "share": share, "target_change": target,
                     "value": value})  # fmt: skip
    return {"nominal": nominal, "budget": study.budget, "rows": rows}


def monte_carlo_trial(index: int, rng: np.random.Generator, study: Study) -> dict:
    """One Monte Carlo trial (module-level and picklable for
    :mod:`tiwfs.analysis.execution.runner`)."""
    perturbation = {t.name: t.draw(rng) for t in study.tolerances}
    metrics = evaluate(study, perturbation, stream=index + 1)
    return {"index": index, "perturbation": perturbation, **metrics}


def summarize(results: Sequence[dict], criterion: str, spec: float | None) -> dict:
    """Mean, standard deviation and error of the mean, percentiles, CDF and yield."""
    values = np.sort(np.array([r[criterion] for r in results], dtype=float))
    count = len(values)
    summary = {
        "trials": count,
        "mean": float(values.mean()),
        "std": float(values.std(ddof=1)) if count > 1 else 0.0,
        "percentiles": {str(p): float(np.percentile(values, p)) for p in (50, 90, 98)},
        "cdf": {"value": values.tolist(), "fraction": ((np.arange(count) + 1) / count).tolist()},
    }
    summary["standard_error"] = summary["std"] / math.sqrt(count)
    flags = [r["delay_in_range"] for r in results if "delay_in_range" in r]
    if flags:
        summary["delay_out_of_range"] = int(sum(not f for f in flags))
    # A deconvolving method's trials whose map is the plain one (its guard fell back).
    summary["fell_back"] = int(sum(bool(r.get("fell_back")) for r in results))
    if spec is not None:
        summary["yield"] = float(np.mean(values <= spec))
        summary["spec"] = spec
    return summary


#: The unit a report shows each kind of tolerance in (SI inside): a length in micrometres, an
#: angle in arcseconds, as tolerances are written in study files.
DISPLAY_UNITS = {"m": ("µm", 1e6), "rad": ("arcsec", 180 * 3600 / math.pi)}


def display_value(layout: Layout, name: str, value: float) -> tuple[float, str]:
    """A tolerance value of degree of freedom ``name`` (SI) in its display unit, and the
    unit's name (``""`` for a dimensionless one)."""
    unit, scale = DISPLAY_UNITS.get(layout.degrees_of_freedom[name].unit.to_string(), ("", 1.0))
    return value * scale, unit
