"""The ``kind = "realign"`` study of ``tiwfs optimize`` (issue 12, problem 3).

Keys (errors name the key and its line)::

    kind = "realign"
    name = "..."
    design = "../../configurations/examples/fizeau_0p5m.toml"   # an aligned design
    tolerances = "fizeau_tolerances.toml"   # its tolerance study: the M2 tolerances, the
                                            # sensor settings that define its own error
    seed = 1
    trials = 4        # trial 0 puts every toleranced M2 motion at +sigmas sigma; the others
                      # draw each uniformly in +-sigmas sigma (seeded)
    sigmas = 3.0
    passes = 2        # measure-solve-apply cycles

    [sensor]   n, pupil_samples, method ("plain" or "deconvolve")
    [motions]  commanded M2 motion = scale ("30 um", "30 arcsec"): the solve's unit of
               motion (regularisation, bounds +-4 scales); default: each toleranced M2
               motion at sigmas sigma

:func:`load_realign_study` gives a :class:`RealignStudy`;
:func:`tiwfs.analysis.optimization.realign.run.run_study` runs it.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path

from tiwfs.analysis.execution.seeding import trial_generator
from tiwfs.analysis.optimization.realign.measurement import Sensor
from tiwfs.analysis.optimization.realign.solve import M2_MOTIONS
from tiwfs.analysis.optimization.solver.study_file import study_section
from tiwfs.analysis.tolerancing.analyses import Tolerance
from tiwfs.analysis.tolerancing.criterion import Evaluator
from tiwfs.analysis.tolerancing.study import load_study
from tiwfs.configurations.design_file import load_design, read_dof
from tiwfs.optics.io.toml_input import Section, TomlDocument


@dataclass(frozen=True)
class RealignStudy:
    """A parsed realignment study."""

    name: str
    nominal: object
    sensor: Sensor
    scales: dict
    perturbations: list
    #: Each toleranced motion's draw range (SI, ``+-``: ``sigmas`` sigma).
    ranges: dict
    passes: int
    sensor_error: float
    seed: int
    design_text: str
    text: str


def sigma(tolerance: Tolerance) -> float:
    """One standard deviation of a tolerance's distribution (SI)."""
    if tolerance.distribution == "uniform":
        return tolerance.value / math.sqrt(3)
    return tolerance.value / tolerance.sigmas


def load_realign_study(study: Mapping | TomlDocument, study_path: Path) -> RealignStudy:
    """Read the study (``study`` the parsed file, ``study_path`` its path)."""
    top = study_section(study, study_path)
    document = top.document
    top.choice("kind", ("realign",))
    folder = Path(study_path).parent
    design_path = (folder / str(top.raw("design", required=True))).resolve()
    if not design_path.is_file():
        raise top.error("design", f"no such design file {design_path}")
    nominal = load_design(design_path)
    if nominal.perturbation:
        raise top.error("design", "the realignment starts from an aligned design: remove its "
                        "[perturbation] table")  # fmt: skip
    tolerance_path = (folder / str(top.raw("tolerances", required=True))).resolve()
    if not tolerance_path.is_file():
        raise top.error("tolerances", f"no such tolerance study {tolerance_path}")
    tolerance_study = load_study(tolerance_path).study
    moved = {t.name: t for t in tolerance_study.tolerances if t.name in M2_MOTIONS}
    if not moved:
        raise top.error("tolerances", f"the study tolerances none of {', '.join(M2_MOTIONS)}")
    sigmas = top.number("sigmas", 3.0, minimum=0.0, strict=True, maximum=10.0)
    trials = top.integer("trials", 4, minimum=1, maximum=1000)
    seed = top.integer("seed", 0, maximum=2**32 - 1)
    section = top.subtable("sensor")
    sensor = Sensor(
        section.integer("n", 512, minimum=64, maximum=4096),
        section.number("pupil_samples", 64.0, minimum=16.0),
        section.choice("method", ("plain", "deconvolve"), "plain"),
    )
    section.reject_unknown()
    scales = _scales(top.subtable("motions"), nominal, moved, sigmas)
    result = RealignStudy(
        name=top.text("name", Path(study_path).stem), nominal=nominal, sensor=sensor,
        scales=scales, perturbations=_draws(moved, sigmas, trials, seed),
        ranges={name: sigmas * sigma(t) for name, t in moved.items()},
        passes=top.integer("passes", 2, minimum=1, maximum=20),
        sensor_error=Evaluator(nominal, tolerance_study.settings).evaluate(nominal)["rms"],
        seed=seed, design_text=design_path.read_text(), text="\n".join(document.lines),
    )  # fmt: skip
    top.reject_unknown()
    return result


def _scales(section: Section, nominal, moved: dict, sigmas: float) -> dict:
    """Each commanded motion's scale: given, or the tolerance at ``sigmas`` sigma."""
    if not section.values:
        return {name: sigmas * sigma(t) for name, t in moved.items()}
    scales = {}
    for name in section.values:
        if name not in M2_MOTIONS:
            raise section.error(name, f"not an M2 motion; known: {', '.join(M2_MOTIONS)}")
        scales[name] = read_dof(section, name, nominal.degrees_of_freedom[name])
        if not scales[name] > 0:
            raise section.error(name, "a scale must be > 0")
    missing = sorted(set(moved) - set(scales))
    if missing:
        raise section.error(next(iter(section.values)), f"the toleranced {missing} must be "
                            "commanded too")  # fmt: skip
    return scales


def _draws(moved: dict, sigmas: float, trials: int, seed: int) -> list[dict]:
    """Trial 0 at ``+sigmas`` sigma on every motion; the others uniform in ``+-`` that."""
    limits = {name: sigmas * sigma(t) for name, t in moved.items()}
    draws = [dict(limits)]
    for k in range(1, trials):
        rng = trial_generator(seed, k)
        draws.append({name: float(rng.uniform(-v, v)) for name, v in limits.items()})
    return draws
