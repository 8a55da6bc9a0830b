"""Every sensor on the same wavefronts and the same photon budget, scored against the truth.

:func:`run_comparison` builds each case once, hands it to every sensor at every photon count
(each measurement its own seeded generator, one trial of the study runner
:func:`~tiwfs.analysis.execution.runner.run_trials`: local processes, a dask cluster,
resumable), and scores the returned map against ``case.phase`` (:func:`score`).  The scores
are in waves at the case's wavelength:

* ``rms_waves``: RMS of retrieved minus true over the pixels the sensor covers, piston
  removed, each isolated pupil region moved by the whole waves that best match the truth
  (:func:`~tiwfs.optics.evaluation.truth.align_whole_waves`, as Table 1 is scored): the best any
  single-wavelength sensor can do, since no such measurement sees whole waves between
  separated segments;
* ``raw_rms_waves``: the same without that alignment;
* ``piston_rms_waves`` (segmented pupils): RMS over segments of the per-segment median error,
  its mean over segments removed, without alignment: the segment-piston recovery;
* ``coverage``: the fraction of the pupil's pixels the sensor returned a value for.
"""

from __future__ import annotations

import contextlib
import math
import re
import tempfile
from collections.abc import Sequence
from dataclasses import dataclass, fields
from pathlib import Path
from typing import Any

import numpy as np

from tiwfs.analysis.comparison.cases import ComparisonCase, build_case
from tiwfs.analysis.comparison.sensors import Sensor, SensorResult
from tiwfs.analysis.execution.runner import run_trials
from tiwfs.analysis.execution.store import TrialStore, study_key
from tiwfs.optics.evaluation.truth import align_whole_waves

#: The seed of the default run.
DEFAULT_SEED = 15
#: Cases of the defocus ramp, which run at the largest photon budget only.
RAMP_PREFIX = "defocus-"
#: The scores of a measurement (:func:`score`).
SCORES = ("rms_waves", "raw_rms_waves", "piston_rms_waves", "coverage")
#: The trial store's version of a measurement: 2 since rows record what each computed
#: (``requested_method``, ``reference_model``, ...) and the retrieval's fringe, leak and guard
#: tests changed; 3 since they record what made the interior (``interior``) and the
#: deconvolution's interior may come from the smooth-phase inversion.  A store of another
#: version is refused, never mixed in.
TRIAL_VERSION = 3


def default_sensors() -> list[Sensor]:
    """Every sensor of the comparison: tiwfs's four rows, Shack-Hartmann (zonal and modal),
    Gerchberg-Saxton and phase diversity."""
    from tiwfs.analysis.comparison.focal_plane_sensors import focal_plane_sensors
    from tiwfs.analysis.comparison.shack_hartmann_sensor import ShackHartmannSensor
    from tiwfs.analysis.comparison.tiwfs_sensors import tiwfs_sensors

    shack_hartmann = [ShackHartmannSensor(), ShackHartmannSensor(reconstructor="modal")]
    return [*tiwfs_sensors(), *shack_hartmann, *focal_plane_sensors()]


def applies(sensor: Sensor, case: ComparisonCase) -> bool:
    """Whether ``sensor`` measures ``case`` (a ``segments_only`` sensor needs segments)."""
    return case.segments is not None or not getattr(sensor, "segments_only", False)


def score(case: ComparisonCase, phase: np.ndarray | None) -> dict[str, float | None]:
    """The scores of a retrieved map (module docstring); all None for no map.

    Raises
    ------
    ValueError
        If ``phase`` is not on ``case.grid``.
    """
    if phase is None:
        return dict.fromkeys(SCORES)
    if phase.shape != case.grid.shape:
        raise ValueError(f"phase must be on the case grid {case.grid.shape}, got {phase.shape}")
    covered = case.support & np.isfinite(phase)
    coverage = float(covered.sum() / case.support.sum())
    if not covered.any():
        return {**dict.fromkeys(SCORES), "coverage": 0.0}
    waves = np.where(covered, phase, 0.0) / (2 * math.pi)
    truth = case.phase / (2 * math.pi)
    raw = waves - truth
    centred = truth - truth[covered].mean()
    aligned = align_whole_waves(waves - waves[covered].mean(), centred, covered, 1.0) - centred
    result = {
        "rms_waves": float(np.std(aligned[covered])),
        "raw_rms_waves": float(np.std(raw[covered])),
        "piston_rms_waves": None,
        "coverage": coverage,
    }
    if case.segments is not None:
        x, y = case.grid.coordinates()
        labels = np.where(covered, case.segments.labels(x, y), -1)
        pistons = [np.median(raw[labels == k]) for k in np.unique(labels[labels >= 0])]
        result["piston_rms_waves"] = float(np.std(pistons))
    return result


@dataclass(frozen=True)
class Measurement:
    """One sensor on one case at one photon budget: its result and its scores."""

    sensor: str
    case: str
    photons: float
    result: SensorResult
    scores: dict[str, float | None]
    rank: int = 0  # the sensor's place in the run's sensor list (the tables' row order)

    def row(self) -> dict:
        """The results.json entry (no map)."""
        r = self.result
        return {
            "sensor": self.sensor,
            "case": self.case,
            "photons": self.photons,
            **self.scores,
            "failure": r.failure,
            "seconds": r.seconds,
            "pixels": r.pixels,
            "photons_received": r.photons,
            "notes": r.notes,
            "method": r.method,
            "fell_back": r.fell_back,
            "requested_method": r.requested_method,
            "reference_model": r.reference_model,
            "reference_kernel": r.reference_kernel,
            "interior": r.interior,
            "apodization": r.apodization,
        }

    @classmethod
    def from_row(cls, row: dict, rank: int = 0) -> Measurement:
        """The measurement of a :meth:`row` (as the trial store keeps it): no map."""
        scores = {key: row[key] for key in SCORES}
        recorded = {field.name for field in fields(SensorResult)} - {"phase", "photons"}
        result = SensorResult(
            phase=None, photons=row["photons_received"], **{name: row[name] for name in recorded}
        )
        return cls(row["sensor"], row["case"], row["photons"], result, scores, rank)


def measurement_plan(
    cases: Sequence[ComparisonCase], photons: Sequence[float], sensors: Sequence[Sensor]
) -> list[tuple[int, int, int]]:
    """``(case k, budget j, sensor i)`` of every measurement of a run, nested in that order.

    The defocus ramp (:data:`RAMP_PREFIX`) runs at the largest budget only: it measures the
    dynamic range, not the noise; a ``segments_only`` sensor measures segmented cases only.
    """
    return [
        (k, j, i)
        for k, case in enumerate(cases)
        for j, budget in enumerate(photons)
        if not (case.name.startswith(RAMP_PREFIX) and budget != max(photons))
        for i, sensor in enumerate(sensors)
        if applies(sensor, case)
    ]


@dataclass(frozen=True)
class ComparisonRun:
    """What every measurement of a run shares: the study runner's context (picklable, sent
    once to each worker)."""

    cases: tuple[ComparisonCase, ...]
    photons: tuple[float, ...]
    sensors: tuple[Sensor, ...]
    seed: int
    plan: tuple[tuple[int, int, int], ...]


def measurement_trial(index: int, rng: np.random.Generator, run: ComparisonRun) -> dict:
    """Measurement ``run.plan[index]``'s :meth:`Measurement.row` and rank, one trial of
    :func:`tiwfs.analysis.execution.runner.run_trials` (module-level, picklable).

    ``rng`` goes unused: measurement ``(k, j, i)`` draws from
    ``numpy.random.default_rng([seed, k, j, i])``, a function of the seed and its place in
    the run only (so still the same on any executor, in any order), which keeps the noise of
    the serial harness and so the published tables.
    """
    k, j, i = run.plan[index]
    case, budget, sensor = run.cases[k], run.photons[j], run.sensors[i]
    result = sensor.measure(case, budget, np.random.default_rng([run.seed, k, j, i]))
    return {"rank": i, "row": Measurement(sensor.name, case.name, budget, result,
                                          score(case, result.phase), i).row()}  # fmt: skip


def _described(sensor: Sensor) -> str:
    """A sensor's settings for the trial store's key: its repr without object addresses
    (a function's repr holds one, which changes from run to run)."""
    return re.sub(r" at 0x[0-9a-fA-F]+", "", repr(sensor))


def run_comparison(
    case_names: Sequence[str],
    photons: Sequence[float],
    sensors: Sequence[Sensor] | None = None,
    seed: int = DEFAULT_SEED,
    out: str | Path | None = None,
    **runner: Any,
) -> tuple[list[ComparisonCase], list[Measurement]]:
    """Every sensor on every case at every photon budget, on the study runner.

    Parameters
    ----------
    case_names : sequence of str
        :func:`~tiwfs.analysis.comparison.cases.build_case` names.
    photons : sequence of float
        Photon budgets (photons through the main pupil per measurement), each > 0.  The
        defocus ramp (:data:`RAMP_PREFIX`) runs at the largest only.
    sensors : sequence of Sensor, optional
        Default :func:`default_sensors`.
    seed : int
        Measurement ``(case k, budget j, sensor i)`` draws from
        ``numpy.random.default_rng([seed, k, j, i])``: the same noise on every rerun, on any
        executor.
    out : str or Path, optional
        Folder of the run's trial store (``trials.sqlite``, one row per measurement, which
        ``resume=True`` finishes); default a temporary folder, removed after the run.
    **runner
        To :func:`~tiwfs.analysis.execution.runner.run_trials`: ``resume``, ``scheduler``,
        ``workers``, ``progress`` (as for ``tiwfs tolerance``).  Each measurement is one
        trial; the cases are built once, here, and sent once to each worker.

    Returns
    -------
    cases, measurements
        The cases built, and one :class:`Measurement` per sensor, case and budget (in that
        nesting: case, budget, sensor).  Their ``result.phase`` is None: the trial store
        keeps each measurement's scores, not its map.
    """
    for value in photons:
        if not (math.isfinite(value) and value > 0):
            raise ValueError(f"photons must be finite numbers > 0, got {value!r}")
    sensors = default_sensors() if sensors is None else list(sensors)
    cases = [build_case(name) for name in case_names]
    budgets = tuple(float(value) for value in photons)
    plan = measurement_plan(cases, budgets, sensors)
    run = ComparisonRun(tuple(cases), budgets, tuple(sensors), seed, tuple(plan))
    key = study_key(function=f"measurement_trial/{TRIAL_VERSION}", cases=list(case_names),
                    photons=budgets, sensors=[_described(s) for s in sensors])  # fmt: skip
    with contextlib.ExitStack() as stack:
        folder = out if out is not None else stack.enter_context(tempfile.TemporaryDirectory())
        Path(folder).mkdir(parents=True, exist_ok=True)
        store = stack.enter_context(TrialStore.in_directory(folder, key))
        trials = run_trials(measurement_trial, len(plan), store, context=run, seed=seed, **runner)
    return cases, [Measurement.from_row(trial["row"], trial["rank"]) for trial in trials]
