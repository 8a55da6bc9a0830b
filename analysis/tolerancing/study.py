"""Tolerance-study files (TOML): the design, the criterion, tolerances, analyses, N and seed.

Example (``analysis/examples/fizeau_tolerances.toml`` has a full one)::

    name = "Fizeau M2 and delay line"
    design = "../../configurations/examples/fizeau_0p5m.toml"   # relative to this file
    seed = 1
    trials = 200
    criterion = "rms"              # rms, ptv, rms_sub or ptv_sub of the retrieval error
    spec = "10 nm"                 # Monte Carlo yield limit
    budget = "4 nm"                # allowed criterion increase, for inverse sensitivity
    compensators = ["focus", "pointing", "delay"]
    analyses = ["sensitivity", "inverse", "monte_carlo", "baseline", "source_size"]

    [settings]                     # how frames are made (tolerancing.criterion.Settings)
    n = 1024
    pupil_samples = 129
    method = "plain"              # plain, deconvolve, phase-shift or phase-shift-deconvolve
    # phase_steps = [0.0, 1.5708, 3.1416, 4.7124]   # radians, for the phase-shift methods

    [reference_aberration]         # the WFE the sensor measures, Noll = RMS
    5 = "20 nm"

    [[tolerance]]
    name = "m2_decenter_x"         # a degree of freedom of the design's layout
    value = "20 um"                # +- value (the distribution's width)
    distribution = "normal"        # normal (value = 2 sigma), uniform or truncated

Unknown keys, unknown or repeated tolerance names, a distribution without its width, counts
that are not whole numbers or exceed their caps (:data:`MAX_TRIALS`, :data:`MAX_N`, the memory
of :func:`frame_bytes` against :data:`MAX_TRIAL_BYTES`), a bandwidth wider than the wavelength,
a spec or budget <= 0, and a missing design are :class:`~tiwfs.optics.io.toml_input.InputError`
naming the file, the key, the value, the limit and the line.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from tiwfs.analysis.tolerancing.analyses import CRITERIA, DISTRIBUTIONS, Study, Tolerance
from tiwfs.analysis.tolerancing.criterion import Settings
from tiwfs.analysis.tolerancing.sweeps import SWEEPS
from tiwfs.configurations.design_file import load_design, read_dof
from tiwfs.optics.io.toml_input import InputError, Section, TomlDocument, read_text
from tiwfs.optics.retrieval.phase_shift import FOUR_STEPS, phase_shift_weights
from tiwfs.optics.retrieval.retriever import METHODS

ANALYSES = ("sensitivity", "inverse", "monte_carlo", *SWEEPS)

#: Caps on a study's counts, so that a slip (``trials = 1e300``, ``n = 1e9``) is an error
#: before any analysis runs: the seed is a numpy ``SeedSequence`` entropy, the trials a
#: store index, ``n`` a frame's side.
MAX_SEED, MAX_TRIALS, MAX_N = 2**63 - 1, 1_000_000, 8192
#: Complex n x n arrays alive per frame in a trial (the frame, its FFT, the lobe, the field).
ARRAYS_PER_FRAME = 4
#: The memory one trial may need, bytes (each worker runs one trial at a time).
MAX_TRIAL_BYTES = 8 * 2**30


@dataclass(frozen=True)
class StudyFile:
    """A parsed study: the :class:`~tiwfs.analysis.tolerancing.analyses.Study`, its analyses and
    its text."""

    study: Study
    name: str
    analyses: tuple[str, ...]
    text: str
    source: str
    design_text: str


def load_study(path: str | Path, wavelengths: tuple[float, float] | None = None) -> StudyFile:
    """Read a study file (its design path is relative to the study file); ``wavelengths``:
    the range of wavelengths the user allows (metres), over the study's ``wavelength_limits``
    key, which in turn applies to its design over the design's own."""
    path = Path(path)
    document = TomlDocument.read(path, wavelengths)
    top = Section(document, document.data)
    top.wavelength_limits()
    design_name = top.raw("design", required=True)
    design_path = (path.parent / str(design_name)).resolve()
    if not design_path.is_file():
        raise top.error("design", f"no such design file {design_path}")
    layout = load_design(design_path, document.wavelengths)
    name = top.text("name", path.stem)
    seed = top.integer("seed", 0, maximum=MAX_SEED)
    trials = top.integer("trials", 100, minimum=1, maximum=MAX_TRIALS)
    criterion = top.choice("criterion", CRITERIA, "rms")
    spec, budget = (_positive_length(top, key) for key in ("spec", "budget"))
    compensators = top.raw("compensators", ["delay"])
    if not isinstance(compensators, list) or not set(compensators) <= {
        "delay",
        "focus",
        "pointing",
    }:
        raise top.error("compensators", "expected a list among 'delay', 'focus', 'pointing'")
    analyses = top.raw("analyses", ["sensitivity", "monte_carlo"])
    if not isinstance(analyses, list) or not analyses:
        raise top.error("analyses", f"expected a non-empty list among {', '.join(ANALYSES)}")
    for analysis in analyses:
        if analysis not in ANALYSES:
            raise top.error(
                "analyses", f"unknown analysis {analysis!r}; known: {', '.join(ANALYSES)}"
            )
    if "inverse" in analyses and budget is None:
        raise top.error("budget", "the inverse analysis needs a budget (e.g. '4 nm')")
    settings = _settings(
        top.subtable("settings"), top.subtable("reference_aberration"), layout.wavelength
    )
    tolerances = _tolerances(top, layout)
    if {"sensitivity", "inverse", "monte_carlo"} & set(analyses) and not tolerances:
        raise top.error("tolerance", "sensitivity and Monte Carlo need [[tolerance]] tables")
    top.reject_unknown()
    try:
        study = Study(layout, settings, tuple(tolerances), tuple(compensators), criterion, spec,
                      budget, trials, seed)  # fmt: skip
    except ValueError as error:
        raise InputError(f"{document.source}: {error}") from None
    return StudyFile(study, name, tuple(analyses), "\n".join(document.lines), str(path),
                     read_text(design_path))  # fmt: skip


def _positive_length(section: Section, key: str) -> float | None:
    """An optional length that must be > 0 (a spec or a budget: 0 or less yields nothing)."""
    value = section.length(key)
    if value is not None and not value > 0:
        raise section.error(key, "must be > 0 m")
    return value


def frame_bytes(n: int, frames: int) -> int:
    """Memory one trial needs for ``frames`` frames of ``n x n`` pixels, bytes.

    Each frame and its complex FFT, with the OTF lobe and the pupil-plane field, are held at
    once: about :data:`ARRAYS_PER_FRAME` complex ``n x n`` arrays (16 bytes a pixel) each.
    """
    return 16 * n * n * ARRAYS_PER_FRAME * max(frames, 1)


def _settings(section: Section, aberration: Section, wavelength: float) -> Settings:
    terms = {}
    for key in list(aberration.values):
        if not key.isdigit() or int(key) < 1:
            raise aberration.error(key, "a Noll index (an integer >= 1) is expected")
        terms[int(key)] = aberration.length(key)
    n = section.integer("n", 1024, minimum=16, maximum=MAX_N)
    values = {
        "n": n,
        "pupil_samples": section.number("pupil_samples", 129.0, minimum=4, maximum=n / 2),
        "method": section.choice("method", METHODS, "plain"),
        "phase_steps": _phase_steps(section),
        "remove_tilt": section.boolean("remove_tilt", False),
        "photons": section.number("photons", None, minimum=0, strict=True),
        "read_noise": section.number("read_noise", 0.0, minimum=0),
        # A band as wide as the wavelength is no longer quasi-monochromatic light.
        "bandwidth": section.length("bandwidth", 0.0, minimum=0.0, maximum=wavelength),
        "source_diameter": section.angle("source_diameter", 0.0),
    }
    section.reject_unknown()
    needed = frame_bytes(n, len(values["phase_steps"]))
    if needed > MAX_TRIAL_BYTES:
        raise section.error(
            "n",
            f"a trial would need about {needed / 2**30:.3g} GiB of memory (limit "
            f"{MAX_TRIAL_BYTES / 2**30:g} GiB): lower settings.n",
        )
    try:
        return Settings(reference_aberration=terms, **values)
    except ValueError as error:
        raise section.error("n", str(error)) from None


def _phase_steps(section: Section) -> tuple[float, ...]:
    """The ``phase_steps`` key (radians): only for the phase-shift methods; four uniform steps
    when absent."""
    if not section.has("phase_steps"):
        return FOUR_STEPS
    steps = section.raw("phase_steps")
    if not section.raw("method", "plain").startswith("phase-shift"):
        raise section.error("phase_steps", "only the phase-shift methods take phase steps")
    if not isinstance(steps, list) or not all(
        isinstance(v, int | float) and not isinstance(v, bool) for v in steps
    ):
        raise section.error("phase_steps", "expected a list of phase steps in radians")
    try:
        phase_shift_weights(steps)
    except ValueError as error:
        raise section.error("phase_steps", str(error)) from None
    return tuple(float(v) for v in steps)


def _tolerances(top: Section, layout) -> list[Tolerance]:
    tables = top.raw("tolerance", [])
    if not isinstance(tables, list):
        raise top.error("tolerance", "expected [[tolerance]] tables")
    tolerances = []
    for index, table in enumerate(tables):
        section = Section(top.document, table, "tolerance", index)
        name = section.text("name", required=True)
        if name not in layout.degrees_of_freedom:
            known = ", ".join(sorted(layout.degrees_of_freedom))
            raise section.error(
                "name", f"unknown tolerance for the {layout.KIND} layout; known: {known}"
            )
        if name in (t.name for t in tolerances):
            raise section.error("name", "this tolerance is already given: name each one once")
        distribution = section.choice("distribution", DISTRIBUTIONS, "normal")
        if not section.has("value"):
            raise section.error(
                "name",
                f"the {distribution} distribution needs its width: "
                "add value = '...' (the +- tolerance)",
            )
        value = read_dof(section, "value", layout.degrees_of_freedom[name])
        if not value > 0:
            raise section.error("value", "must be > 0")
        sigmas = section.number("sigmas", 2.0, minimum=0, strict=True, maximum=100.0)
        section.reject_unknown()
        tolerances.append(Tolerance(name, value, distribution, sigmas))
    return tolerances
