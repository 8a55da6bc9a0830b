"""The four validation cases of Henault 2005, section 3 and Table 1, from frames alone.

Common parameters (section 3): 2R = 500 mm, F = 5 m, B = 1 m, C_A = 1, a 1024 x 1024 array;
per case the pupil sampling, wavelength and reference diameter of Table 1.  Each case is
simulated (forward model), reduced to a detector :class:`~tiwfs.optics.io.frame.Frame`, and
retrieved by a :class:`~tiwfs.optics.retrieval.retriever.Retriever` that sees only that frame and
the known pupil support.  The truth is used afterwards, for the comparison only.  Besides this plain
retrieval (eq. 17, the paper's own), each case may be retrieved by the other methods of
:data:`~tiwfs.optics.retrieval.retriever.METHODS` (:data:`EXTRA_METHODS`): the deconvolution solves
eq. 15 on the same frame; the phase-shift methods read four frames with the reference arm stepped by
0, pi/2, pi and 3 pi/2 (:data:`~tiwfs.optics.retrieval.phase_shift.FOUR_STEPS`).

Cases 1 and 3 are fully specified by the paper (a one-wave PTV defocus; seven hexagons with
published pistons).  The inputs of cases 2 and 4 are not published: we build a coma +
astigmatism mix and a seeded von Karman screen whose PTV and RMS match Table 1 (within 2 %),
and say so in the output.
"""

from __future__ import annotations

import json
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from scipy.optimize import brentq

from tiwfs.optics.evaluation.metrics import Comparison
from tiwfs.optics.evaluation.truth import compare_to_truth, on_retrieval_grid
from tiwfs.optics.io.frame import Frame
from tiwfs.optics.propagation.forward import ForwardModel
from tiwfs.optics.propagation.two_arm import TwoArmPupil, two_arm_pupil
from tiwfs.optics.pupil.apertures import Aperture, CircularPupil, HexSegmentedPupil
from tiwfs.optics.pupil.grid import PupilGrid
from tiwfs.optics.pupil.sampling import Geometry, Sampling
from tiwfs.optics.pupil.screens import phase_screen
from tiwfs.optics.pupil.zernike import synthesize
from tiwfs.optics.retrieval.phase_shift import FOUR_STEPS
from tiwfs.optics.retrieval.retriever import Retrieval, Retriever

PUPIL_DIAMETER = 0.5  # m
FOCAL_LENGTH = 5.0  # m
BASELINE = 1.0  # m
AMPLITUDE_RATIO = 1.0
ARRAY_SIZE = 1024

#: Table 1 of Henault 2005, in waves and percent.
PUBLISHED = {
    1: dict(reference_ptv=0.983, reference_rms=0.283, retrieved_ptv=0.898, retrieved_rms=0.273,
            difference_ptv=0.090, difference_rms=0.018, ratio_ptv_percent=9.1,
            ratio_rms_percent=6.4),
    2: dict(reference_ptv=1.727, reference_rms=0.333, retrieved_ptv=1.620, retrieved_rms=0.326,
            difference_ptv=0.123, difference_rms=0.013, ratio_ptv_percent=7.1,
            ratio_rms_percent=4.0),
    3: dict(reference_ptv=0.997, reference_rms=0.324, retrieved_ptv=0.997, retrieved_rms=0.323,
            difference_ptv=0.182, difference_rms=0.011, ratio_ptv_percent=18.2,
            ratio_rms_percent=3.5),
    4: dict(reference_ptv=3.395, reference_rms=0.925, retrieved_ptv=3.281, retrieved_rms=0.920,
            difference_ptv=0.251, difference_rms=0.016, ratio_ptv_percent=7.4,
            ratio_rms_percent=1.7),
}  # fmt: skip

#: Case 3 pistons in waves: the central segment, then clockwise from the +y axis.
SEGMENT_PISTONS_WAVES = (0.0, 0.5, 0.25, -0.25, -0.5, -0.25, 0.25)

#: Case 3 segment gap in pupil pixels.  The paper does not give it, but its Figure 8(b) shows
#: "a blurred picture of the transmission map", i.e. visible gaps; one pixel is the narrowest
#: gap the 129-pixel sampling can hold.  The difference map is sensitive to it (see docs/paper.md).
SEGMENT_GAP_PIXELS = 1

#: Seeds tried, in order, for the case 4 screen until its PTV/RMS ratio matches Table 1.
SCREEN_SEEDS = range(2005, 2205)


@dataclass(frozen=True)
class PaperCase:
    """One column of Table 1."""

    number: int
    title: str
    pupil_samples: int
    wavelength: float
    reference_diameter: float

    @property
    def pupil_pixel(self) -> float:
        return PUPIL_DIAMETER / self.pupil_samples

    @property
    def sampled_radius(self) -> float:
        """Radius reached by the pupil's pixel centres: ``P`` samples across span ``(P - 1)/2``.

        With this reading of "pupil sampling 129 x 129" the one-wave defocus of case 1 has
        the paper's reference PTV and RMS (0.984 and 0.284 waves against 0.983 and 0.283),
        whereas a mask of radius ``P/2`` pixels gives 1.000 and 0.289.  The centres on the rim
        itself are outside the mask (docs/conventions.md).
        """
        return (self.pupil_samples - 1) / 2 * self.pupil_pixel

    @property
    def geometry(self) -> Geometry:
        return Geometry(PUPIL_DIAMETER / 2, self.reference_diameter / 2, BASELINE)

    @property
    def sampling(self) -> Sampling:
        return Sampling.from_pupil_pixel(
            ARRAY_SIZE, self.wavelength, FOCAL_LENGTH, self.pupil_pixel
        )

    @property
    def published(self) -> dict[str, float]:
        return PUBLISHED[self.number]


CASES = (
    PaperCase(1, "Pure defocus", 129, 0.6328e-6, 0.050),
    PaperCase(2, "Low spatial frequency defects", 99, 0.6328e-6, 0.050),
    PaperCase(3, "Segmented mirrors defects (piston)", 129, 1.0e-6, 0.025),
    PaperCase(4, "Random turbulence defects", 99, 0.6328e-6, 0.040),
)


@dataclass(frozen=True)
class CaseInput:
    """The simulated truth of one case on the full pupil grid."""

    aperture: Aperture
    wfe: np.ndarray  # metres, on the (n, n) pupil grid, 0 outside the pupil
    note: str


def _ptv_rms(wfe: np.ndarray, mask: np.ndarray) -> tuple[float, float]:
    values = wfe[mask] - wfe[mask].mean()
    return float(np.ptp(values)), float(values.std())


def build_input(case: PaperCase) -> CaseInput:
    """The reference WFE of a case (section 3), in metres on the pupil grid."""
    x, y = PupilGrid(ARRAY_SIZE, case.pupil_pixel).coordinates()
    radius = PUPIL_DIAMETER / 2
    lam = case.wavelength
    if case.number == 3:
        gap = SEGMENT_GAP_PIXELS * case.pupil_pixel
        aperture = HexSegmentedPupil.inscribed(case.sampled_radius, rings=1, gap=gap)
        wfe = aperture.segment_opd(x, y, lam * np.asarray(SEGMENT_PISTONS_WAVES))
        note = (
            "7 hexagons with the published pistons; segment gap not published, "
            f"{SEGMENT_GAP_PIXELS} pupil pixel ({gap * 1e3:.1f} mm) assumed"
        )
        return CaseInput(aperture, wfe, note)
    aperture = CircularPupil(case.sampled_radius)
    mask = aperture.inside(x, y)
    if case.number == 1:
        # A focus shift: a pure rho^2 term of one wave PTV over the disk of radius R.
        wfe = lam * ((x**2 + y**2) / radius**2) * mask
        return CaseInput(aperture, wfe, "defocus, 1 wave PTV over the disk of radius R (published)")
    target = PUBLISHED[case.number]
    target_ratio = target["reference_ptv"] / target["reference_rms"]
    if case.number == 2:
        astigmatism = synthesize({6: 1.0}, x, y, radius, mask)
        coma = synthesize({8: 1.0}, x, y, radius, mask)

        def mix(angle: float) -> np.ndarray:
            return math.cos(angle) * astigmatism + math.sin(angle) * coma

        # PTV/RMS runs from about 2 sqrt(6) (astigmatism) to 2 sqrt(8) (coma), not monotonically:
        # Table 1's ratio is reached at several angles. Take the mix nearest astigmatism, the
        # first crossing from angle 0 (on a 1-degree scan), so the choice does not hang on
        # which root a solver happens to land on.
        def excess(angle: float) -> float:
            return np.divide(*_ptv_rms(mix(angle), mask)) - target_ratio

        scan = np.deg2rad(np.arange(91.0))
        first = next(k for k, a in enumerate(scan) if excess(a) >= 0)
        angle = brentq(excess, scan[first - 1], scan[first])
        shape = mix(angle)
        note = (
            f"not published: Z6 astigmatism {math.cos(angle):.3f} + Z8 coma {math.sin(angle):.3f}"
            " (unit-RMS mix), scaled to Table 1's PTV/RMS"
        )
    else:
        for seed in SCREEN_SEEDS:
            screen = phase_screen(256, case.pupil_pixel, r0=0.1, outer_scale=20.0, rng=seed)
            shape = np.zeros_like(mask, dtype=float)
            half = ARRAY_SIZE // 2
            shape[half - 128 : half + 128, half - 128 : half + 128] = screen
            shape *= mask
            ratio = np.divide(*_ptv_rms(shape, mask))
            if abs(ratio / target_ratio - 1) < 0.01:
                break
        else:
            raise RuntimeError("no seeded screen matched Table 1's PTV/RMS ratio")
        note = (
            f"not published: von Karman screen (L0 = 20 m, seed {seed}) scaled to Table 1's PTV/RMS"
        )
    _, rms = _ptv_rms(shape, mask)
    wfe = shape * (target["reference_rms"] * lam / rms)
    return CaseInput(aperture, wfe, note)


@dataclass(frozen=True)
class MethodResult:
    """One retrieval of a case and its comparison with the truth."""

    retrieval: Retrieval
    reference: np.ndarray  # truth on this retrieval's grid (metres)
    comparison: Comparison


@dataclass(frozen=True)
class ExtraMethod:
    """How Table 1 shows a method besides the plain one: a difference row and a caption line."""

    label: str  # the difference rows' label, at most 16 characters
    json_key: str  # the key of its eight metrics in each case of table1.json
    caption: str  # what the rows are, after the label


#: The methods a case may add to its plain retrieval, in the order their rows are printed.
EXTRA_METHODS = {
    "deconvolve": ExtraMethod(
        "DECONVOLVED DIFF",
        "tiwfs_deconvolved",
        "the same frames retrieved by solving eq. 15 (no paper figure)",
    ),
    "phase-shift": ExtraMethod(
        "PHASE-SHIFT DIFF",
        "tiwfs_phase_shift",
        "four frames, reference arm stepped by 0, pi/2, pi, 3pi/2 (no paper figure)",
    ),
    "phase-shift-deconvolve": ExtraMethod(
        "PS+DECONV DIFF",
        "tiwfs_phase_shift_deconvolved",
        "the four stepped frames, eq. 15 solved (no paper figure)",
    ),
}


@dataclass(frozen=True)
class CaseResult:
    """A case's frame, plain retrieval and comparison with its truth, and the other methods'.

    ``extra`` maps each method of :data:`EXTRA_METHODS` that was asked for to its result.
    """

    case: PaperCase
    input: CaseInput
    pupil: TwoArmPupil
    frame: Frame
    retrieval: Retrieval
    reference: np.ndarray  # truth on the retrieval grid (metres)
    comparison: Comparison
    extra: Mapping[str, MethodResult] = field(default_factory=dict)

    def in_waves(self) -> dict[str, float]:
        return self.comparison.in_waves(self.case.wavelength)


def simulate_case(case: PaperCase) -> tuple[CaseInput, TwoArmPupil, Frame]:
    """A case's reference WFE, its two-arm pupil and the noiseless frame it gives."""
    truth = build_input(case)
    pupil = two_arm_pupil(
        ARRAY_SIZE,
        case.pupil_pixel,
        case.geometry,
        main_opd=truth.wfe,
        main_aperture=truth.aperture,
        amplitude_ratio=AMPLITUDE_RATIO,
    )
    (frame,) = ForwardModel(case.sampling).frames(pupil)
    return truth, pupil, frame


def _compared(case: PaperCase, truth: CaseInput, retrieval: Retrieval) -> MethodResult:
    """A retrieval beside the truth sampled on its own grid."""
    reference = on_retrieval_grid(truth.wfe, case.pupil_pixel, retrieval)
    return MethodResult(retrieval, reference, compare_to_truth(reference, retrieval))


def run_case(case: PaperCase, unwrap: str = "auto", methods: Sequence[str] = ()) -> CaseResult:
    """Simulate one case, retrieve it from its frame and compare with the truth.

    Parameters
    ----------
    case : PaperCase
        One column of Table 1.
    unwrap : str
        Unwrapping of every retrieval (:class:`~tiwfs.optics.retrieval.options.RetrievalOptions`).
    methods : sequence of str
        Methods of :data:`EXTRA_METHODS` to run besides the plain one, each compared in
        ``CaseResult.extra``: ``"deconvolve"`` on the same frame, the phase-shift methods on
        the four frames of :data:`~tiwfs.optics.retrieval.phase_shift.FOUR_STEPS` (simulated once).

    Raises
    ------
    ValueError
        For a method that is not one of :data:`EXTRA_METHODS`.
    """
    for method in methods:
        if method not in EXTRA_METHODS:
            raise ValueError(f"methods must be among {tuple(EXTRA_METHODS)}, got {method!r}")
    truth, pupil, frame = simulate_case(case)
    # Every retriever gets the frames (and their steps) and the known support, never the truth.
    plain = _compared(
        case,
        truth,
        Retriever.for_frame(frame, support=truth.aperture, unwrap=unwrap).retrieve(frame),
    )
    stepped = None
    extra = {}
    for method in (m for m in EXTRA_METHODS if m in methods):  # the table's order, once each
        if method.startswith("phase-shift"):
            if stepped is None:  # simulated once for both phase-shift methods
                stepped = ForwardModel(case.sampling).frames(pupil, FOUR_STEPS)
            data = stepped
            solver = Retriever.for_frames(
                stepped, FOUR_STEPS, method, support=truth.aperture, unwrap=unwrap
            )
        else:
            data = frame
            solver = Retriever.for_frame(frame, method, support=truth.aperture, unwrap=unwrap)
        extra[method] = _compared(case, truth, solver.retrieve(data))
    return CaseResult(
        case, truth, pupil, frame, plain.retrieval, plain.reference, plain.comparison, extra
    )


def _extra_methods(results: list[CaseResult]) -> list[str]:
    """The extra methods every result holds, in :data:`EXTRA_METHODS` order."""
    return [m for m in EXTRA_METHODS if results and all(m in r.extra for r in results)]


ROWS = (
    ("REFERENCE WFE", "PTV", "reference_ptv"),
    ("", "RMS", "reference_rms"),
    ("RETRIEVED WFE", "PTV", "retrieved_ptv"),
    ("", "RMS", "retrieved_rms"),
    ("DIFFERENCE MAP", "PTV", "difference_ptv"),
    ("", "RMS", "difference_rms"),
    ("ERROR RATIO (%)", "PTV", "ratio_ptv_percent"),
    ("", "RMS", "ratio_rms_percent"),
)


def format_table(results: list[CaseResult]) -> str:
    """Table 1 with the paper's figure next to ours (``paper | tiwfs``) on every row."""
    label_width, cell = 24, 17
    head = " " * label_width + "".join(f"{'Case ' + str(r.case.number):>{cell}}" for r in results)
    sub = " " * label_width + "".join(f"{'paper | tiwfs':>{cell}}" for _ in results)
    lines = [head, sub]
    inputs = [
        ("Pupil sampling", lambda c: f"{c.pupil_samples} x {c.pupil_samples}"),
        ("Wavelength (um)", lambda c: f"{c.wavelength * 1e6:g}"),
        ("Reference diam. (mm)", lambda c: f"{c.reference_diameter * 1e3:g}"),
    ]
    for label, value in inputs:
        lines.append(
            f"{label:<{label_width}}" + "".join(f"{value(r.case):>{cell}}" for r in results)
        )
    for group, metric, key in ROWS:
        label = f"{group:<16}{metric:>6}  "
        cells = []
        for r in results:
            ours = r.in_waves()[key]
            digits = 1 if key.startswith("ratio") else 3
            cells.append(f"{r.case.published[key]:.{digits}f} | {ours:.{digits}f}")
        lines.append(f"{label:<{label_width}}" + "".join(f"{c:>{cell}}" for c in cells))
    for method in _extra_methods(results):
        for metric, key in (("PTV", "difference_ptv"), ("RMS", "difference_rms")):
            label = f"{EXTRA_METHODS[method].label:<16}{metric:>6}  "
            cells = [
                f"- | {r.extra[method].comparison.in_waves(r.case.wavelength)[key]:.5f}"
                + ("*" if r.extra[method].retrieval.fell_back else "")
                for r in results
            ]
            lines.append(f"{label:<{label_width}}" + "".join(f"{c:>{cell}}" for c in cells))
    lines.append("")
    lines.append("WFE in waves; piston removed; metrics over the main pupil support.")
    if any(solved.retrieval.fell_back for r in results for solved in r.extra.values()):
        lines.append("* the deconvolution's guard returned the plain map (it was not kept)")
    for r in results:
        lines.append(
            f"Case {r.case.number} input: {r.input.note}; unwrapping: {r.retrieval.unwrap}"
        )
    return "\n".join(lines)


def format_caption(results: list[CaseResult]) -> str:
    """What the printed Table 1 shows: the paper's figures beside ours, and how ours were got."""
    lines = ["Henault 2005, Table 1: paper | tiwfs (plain crossed-OTF retrieval, from frames)"]
    for method in _extra_methods(results):
        lines.append(f"{EXTRA_METHODS[method].label}: {EXTRA_METHODS[method].caption}")
    return "\n".join(lines)


def results_json(results: list[CaseResult]) -> dict:
    """Machine-readable Table 1: per case the published and retrieved figures, and each extra
    method's under its :attr:`ExtraMethod.json_key`."""
    return {
        "parameters": {
            "pupil_diameter_m": PUPIL_DIAMETER,
            "focal_length_m": FOCAL_LENGTH,
            "baseline_m": BASELINE,
            "amplitude_ratio": AMPLITUDE_RATIO,
            "array_size": ARRAY_SIZE,
        },
        "cases": [
            {
                "case": r.case.number,
                "title": r.case.title,
                "pupil_samples": r.case.pupil_samples,
                "wavelength_m": r.case.wavelength,
                "reference_diameter_m": r.case.reference_diameter,
                "input": r.input.note,
                "unwrap": r.retrieval.unwrap,
                "method": r.retrieval.method,
                "tiwfs": r.in_waves(),
                "paper": r.case.published,
                **{
                    EXTRA_METHODS[method].json_key: {
                        **solved.comparison.in_waves(r.case.wavelength),
                        # What made the map: a deconvolving method's guard may return plain's.
                        "method": solved.retrieval.method,
                        "fell_back": solved.retrieval.fell_back,
                    }
                    for method, solved in r.extra.items()
                },
            }
            for r in results
        ],
    }


def write_table1(
    results: list[CaseResult], out: str | Path, figures: bool = True
) -> tuple[dict, list[Path]]:
    """Write ``table1.json`` (:func:`results_json`) and, with ``figures``, each case's PNGs.

    Parameters
    ----------
    results : list of CaseResult
        The cases run.
    out : str or path-like
        Folder, made if missing.
    figures : bool
        Also write the figures of :func:`write_figures`.

    Returns
    -------
    table : dict
        The JSON table written.
    figure_paths : list of Path
        The figures written (none without ``figures``).
    """
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    table = results_json(results)
    (out / "table1.json").write_text(json.dumps(table, indent=2) + "\n")
    figure_paths = [p for r in results for p in write_figures(r, out)] if figures else []
    return table, figure_paths


def write_figures(result: CaseResult, out: Path) -> list[Path]:
    """PNG figures of one case: PSF, MTF, the four-panel strip and the cross-sections."""
    from tiwfs.analysis.paper import figures  # matplotlib only when figures are asked for

    stem = out / f"case{result.case.number}"
    title = f"Case {result.case.number}: {result.case.title}"
    paths = [Path(f"{stem}_{name}.png") for name in ("psf", "mtf", "strip", "cross_section")]
    figures.psf_figure(result.frame, paths[0], title)
    figures.mtf_figure(result.frame, paths[1], title)
    figures.strip_figure(result.reference, result.retrieval, title, paths[2])
    figures.cross_section_figure(result.reference, result.retrieval, title, paths[3])
    return paths
