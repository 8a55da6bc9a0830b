"""Every sensor on the same wavefronts and the same photon budget, scored against the truth.

:func:`run_comparison` builds each case once, hands it to every sensor at every photon count
(each measurement its own seeded generator), and scores the returned map against
``case.phase`` (:func:`score`).  The scores are in waves at the case's wavelength:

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

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np

from tiwfs.analysis.comparison.cases import ComparisonCase, build_case
from tiwfs.analysis.comparison.sensors import Sensor, SensorResult
from tiwfs.optics.evaluation.truth import align_whole_waves

#: The seed of the default run.
DEFAULT_SEED = 15
#: Cases of the defocus ramp, which run at the largest photon budget only.
RAMP_PREFIX = "defocus-"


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
    keys = ("rms_waves", "raw_rms_waves", "piston_rms_waves", "coverage")
    if phase is None:
        return dict.fromkeys(keys)
    if phase.shape != case.grid.shape:
        raise ValueError(f"phase must be on the case grid {case.grid.shape}, got {phase.shape}")
    covered = case.support & np.isfinite(phase)
    coverage = float(covered.sum() / case.support.sum())
    if not covered.any():
        return {**dict.fromkeys(keys), "coverage": 0.0}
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
        }


def run_comparison(
    case_names: Sequence[str],
    photons: Sequence[float],
    sensors: Sequence[Sensor] | None = None,
    seed: int = DEFAULT_SEED,
    progress: Callable[[str], None] | None = None,
) -> tuple[list[ComparisonCase], list[Measurement]]:
    """Every sensor on every case at every photon budget.

    Parameters
    ----------
    case_names : sequence of str
        :func:`~tiwfs.analysis.comparison.cases.build_case` names.
    photons : sequence of float
        Photon budgets (photons through the main pupil per measurement), each > 0.  The
        defocus ramp (:data:`RAMP_PREFIX`) runs at the largest only: it measures the dynamic
        range, not the noise.
    sensors : sequence of Sensor, optional
        Default :func:`default_sensors`.
    seed : int
        Measurement ``(case k, budget j, sensor i)`` draws from
        ``numpy.random.default_rng([seed, k, j, i])``: the same noise on every rerun.
    progress : callable, optional
        Called with a line per measurement done.

    Returns
    -------
    cases, measurements
        The cases built, and one :class:`Measurement` per sensor, case and budget (in that
        nesting: case, budget, sensor).
    """
    for value in photons:
        if not (math.isfinite(value) and value > 0):
            raise ValueError(f"photons must be finite numbers > 0, got {value!r}")
    sensors = default_sensors() if sensors is None else list(sensors)
    cases = [build_case(name) for name in case_names]
    measurements = []
    for k, case in enumerate(cases):
        for j, budget in enumerate(photons):
            if case.name.startswith(RAMP_PREFIX) and budget != max(photons):
                continue  # the ramp measures dynamic range: once, at the largest budget
            for i, sensor in enumerate(sensors):
                if not applies(sensor, case):
                    continue
                rng = np.random.default_rng([seed, k, j, i])
                result = sensor.measure(case, float(budget), rng)
                scores = score(case, result.phase)
                measured = Measurement(sensor.name, case.name, float(budget), result, scores, i)
                measurements.append(measured)
                if progress is not None:
                    progress(_progress_line(measured))
    return cases, measurements


def _progress_line(m: Measurement) -> str:
    error = m.scores["rms_waves"]
    shown = "no map" if error is None else f"{error:.4f} waves RMS"
    failed = f" ({m.result.failure})" if m.result.failure else ""
    if m.result.fell_back:
        failed += f" (fell back to {m.result.method})"
    return f"{m.case} {m.photons:.0e} {m.sensor}: {shown}, {m.result.seconds:.2f} s{failed}"
