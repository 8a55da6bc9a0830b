"""The four validation cases of Henault 2005 (section 3) against the paper's Table 1.

The published numbers are typed in below from the paper text, independently of
``tiwfs.analysis.paper.cases.PUBLISHED``, and used as the truth.  The four cases are simulated and
retrieved
once per test session (a few seconds in all).
"""

import dataclasses
import json
import math
import re

import numpy as np
import pytest

from tiwfs.analysis.paper import cases as paper
from tiwfs.optics.io.frame import Frame
from tiwfs.optics.pupil.apertures import HexSegmentedPupil
from tiwfs.optics.pupil.sampling import Geometry
from tiwfs.optics.retrieval.retriever import Retriever

# Henault 2005, Table 1 "Synthesis of simulation results" (WFE in waves, ratios in percent).
TABLE_1 = {
    1: {
        "reference_ptv": 0.983, "reference_rms": 0.283,
        "retrieved_ptv": 0.898, "retrieved_rms": 0.273,
        "difference_ptv": 0.090, "difference_rms": 0.018,
        "ratio_ptv_percent": 9.1, "ratio_rms_percent": 6.4,
    },
    2: {
        "reference_ptv": 1.727, "reference_rms": 0.333,
        "retrieved_ptv": 1.620, "retrieved_rms": 0.326,
        "difference_ptv": 0.123, "difference_rms": 0.013,
        "ratio_ptv_percent": 7.1, "ratio_rms_percent": 4.0,
    },
    3: {
        "reference_ptv": 0.997, "reference_rms": 0.324,
        "retrieved_ptv": 0.997, "retrieved_rms": 0.323,
        "difference_ptv": 0.182, "difference_rms": 0.011,
        "ratio_ptv_percent": 18.2, "ratio_rms_percent": 3.5,
    },
    4: {
        "reference_ptv": 3.395, "reference_rms": 0.925,
        "retrieved_ptv": 3.281, "retrieved_rms": 0.920,
        "difference_ptv": 0.251, "difference_rms": 0.016,
        "ratio_ptv_percent": 7.4, "ratio_rms_percent": 1.7,
    },
}  # fmt: skip

# Table 1 input parameters: pupil sampling, wavelength (m), reference pupil diameter (m).
TABLE_1_INPUTS = {
    1: (129, 0.6328e-6, 0.050),
    2: (99, 0.6328e-6, 0.050),
    3: (129, 1.0e-6, 0.025),
    4: (99, 0.6328e-6, 0.040),
}

# Section 3: 2R = 500 mm, F = 5 m, B = 1 m, C_A = 1, 1024 x 1024 array.
SECTION_3 = {
    "pupil_diameter_m": 0.5,
    "focal_length_m": 5.0,
    "baseline_m": 1.0,
    "amplitude_ratio": 1.0,
    "array_size": 1024,
}

# Acceptance of the issue: difference-map RMS within +-20 % of the paper's, PTV within +-35 %.
TOLERANCE = {"difference_rms": 0.20, "difference_ptv": 0.35}

KEYS = tuple(TABLE_1[1])


@pytest.fixture(scope="module")
def results():
    """The four cases, simulated and retrieved once: {case number: CaseResult}."""
    return {case.number: paper.run_case(case) for case in paper.CASES}


def waves(result):
    return result.in_waves()


# --- the code's transcription of the paper --------------------------------------------------


def test_published_table_matches_the_paper():
    assert set(paper.PUBLISHED) == set(TABLE_1)
    for number, row in TABLE_1.items():
        assert paper.PUBLISHED[number] == row, f"case {number}"


def test_case_parameters_match_table_1():
    assert [case.number for case in paper.CASES] == [1, 2, 3, 4]
    for case in paper.CASES:
        samples, wavelength, reference_diameter = TABLE_1_INPUTS[case.number]
        assert case.pupil_samples == samples
        assert case.wavelength == pytest.approx(wavelength, rel=1e-12)
        assert case.reference_diameter == pytest.approx(reference_diameter, rel=1e-12)
        assert case.geometry == Geometry(0.25, reference_diameter / 2, 1.0)
        assert case.sampling.n == 1024
        assert case.sampling.focal_length == 5.0
        assert case.published == TABLE_1[case.number]


# --- acceptance: the difference maps -----------------------------------------------------------

ACCEPTANCE = [
    pytest.param(1, "difference_rms", id="case1-rms"),
    pytest.param(1, "difference_ptv", id="case1-ptv"),
    pytest.param(2, "difference_rms", id="case2-rms"),
    pytest.param(
        2,
        "difference_ptv",
        id="case2-ptv",
        marks=pytest.mark.xfail(
            strict=True,
            reason="known deviation: difference PTV 0.185 waves vs the paper's 0.123 (+50 %); "
            "case 2's coma/astigmatism mix is not published",
        ),
    ),
    pytest.param(3, "difference_rms", id="case3-rms"),
    pytest.param(3, "difference_ptv", id="case3-ptv"),
    pytest.param(
        4,
        "difference_rms",
        id="case4-rms",
        marks=pytest.mark.xfail(
            strict=True,
            reason="known deviation: difference RMS 0.027 waves vs the paper's 0.016 (+69 %); "
            "case 4's turbulent screen is not published",
        ),
    ),
    pytest.param(4, "difference_ptv", id="case4-ptv"),
]


@pytest.mark.parametrize(("number", "key"), ACCEPTANCE)
def test_difference_map_within_issue_tolerance(results, number, key):
    ours = waves(results[number])[key]
    published = TABLE_1[number][key]
    tolerance = TOLERANCE[key]
    assert ours == pytest.approx(published, rel=tolerance), (
        f"case {number} {key}: {ours:.4f} waves vs paper {published:.3f} "
        f"({100 * (ours / published - 1):+.1f} %, allowed +-{100 * tolerance:.0f} %)"
    )


def test_comparison_is_in_waves_with_consistent_ratios(results):
    for number, result in results.items():
        w = waves(result)
        comparison = result.comparison
        lam = result.case.wavelength
        assert w["difference_rms"] == pytest.approx(comparison.difference_rms / lam, rel=1e-12)
        assert w["reference_ptv"] == pytest.approx(comparison.reference_ptv / lam, rel=1e-12)
        ratio_ptv = 100 * w["difference_ptv"] / w["reference_ptv"]
        ratio_rms = 100 * w["difference_rms"] / w["reference_rms"]
        assert w["ratio_ptv_percent"] == pytest.approx(ratio_ptv, rel=1e-9), number
        assert w["ratio_rms_percent"] == pytest.approx(ratio_rms, rel=1e-9), number


# --- the built inputs ----------------------------------------------------------------------------


@pytest.mark.parametrize("number", [2, 4])
@pytest.mark.parametrize("key", ["reference_ptv", "reference_rms"])
def test_unpublished_inputs_match_table_1_reference(results, number, key):
    """Cases 2 and 4 are built to Table 1's reference PTV and RMS (within 2 %)."""
    assert waves(results[number])[key] == pytest.approx(TABLE_1[number][key], rel=0.02)


@pytest.mark.parametrize("number", [2, 4])
def test_unpublished_inputs_on_the_full_pupil_grid(results, number):
    """The same holds for the input map itself, over its own support on the 1024 grid."""
    result = results[number]
    n, pixel = paper.ARRAY_SIZE, result.case.pupil_pixel
    coords = (np.arange(n) - n // 2) * pixel
    mask = result.input.aperture.inside(coords[None, :], coords[:, None])
    values = result.input.wfe[mask] / result.case.wavelength
    values = values - values.mean()
    assert np.ptp(values) == pytest.approx(TABLE_1[number]["reference_ptv"], rel=0.02)
    assert values.std() == pytest.approx(TABLE_1[number]["reference_rms"], rel=0.02)
    assert np.all(result.input.wfe[~mask] == 0)
    assert "not published" in result.input.note


def test_case2_mix_is_the_one_nearest_astigmatism(results):
    """Table 1's PTV/RMS is reached at several astigmatism/coma mixes: the input takes the
    first from pure astigmatism, whatever root a solver would land on (the ratio hangs on a
    few rim pixels, so which root a bracket finds is an accident)."""
    result = results[2]
    match = re.search(r"Z6 astigmatism ([\d.]+) \+ Z8 coma ([\d.]+)", result.input.note)
    astigmatism_weight, coma_weight = float(match[1]), float(match[2])
    assert astigmatism_weight > coma_weight
    n, pixel = paper.ARRAY_SIZE, result.case.pupil_pixel
    coords = (np.arange(n) - n // 2) * pixel
    x, y = coords[None, :], coords[:, None]
    mask = result.input.aperture.inside(x, y)
    # Noll's unit-RMS Z6 and Z8 over the radius R, written out here.
    rho, theta = np.hypot(x, y)[mask] / 0.25, np.arctan2(y, x)[mask]
    z6 = math.sqrt(6) * rho**2 * np.cos(2 * theta)
    z8 = math.sqrt(8) * (3 * rho**3 - 2 * rho) * np.cos(theta)

    def ratio(angle: float) -> float:
        values = math.cos(angle) * z6 + math.sin(angle) * z8
        return np.ptp(values) / (values - values.mean()).std()

    angle = math.atan2(coma_weight, astigmatism_weight)
    target = TABLE_1[2]["reference_ptv"] / TABLE_1[2]["reference_rms"]
    assert ratio(angle) == pytest.approx(target, rel=5e-3)
    assert all(ratio(a) < target for a in np.linspace(0, angle, 60)[:-2])
    mix = math.cos(angle) * z6 + math.sin(angle) * z8
    built = result.input.wfe[mask]
    np.testing.assert_allclose(built / np.abs(built).max(), mix / np.abs(mix).max(), atol=5e-3)


@pytest.mark.parametrize("number", [1, 3])
def test_published_inputs_close_to_table_1_reference(results, number):
    for key in ("reference_ptv", "reference_rms"):
        assert waves(results[number])[key] == pytest.approx(TABLE_1[number][key], rel=0.02)


def test_case1_is_one_wave_defocus(results):
    result = results[1]
    lam = result.case.wavelength
    mask = result.retrieval.mask
    x, y = result.retrieval.x[None, :], result.retrieval.y[:, None]
    expected = lam * (x**2 + y**2) / 0.25**2
    np.testing.assert_allclose(
        result.reference[mask], np.broadcast_to(expected, mask.shape)[mask], rtol=0, atol=1e-9 * lam
    )


def test_case3_reference_is_the_published_piston_map(results):
    """Seven hexagons; centre 0, then clockwise from +y: 1/2, 1/4, -1/4, -1/2, -1/4, 1/4 waves."""
    result = results[3]
    aperture = result.input.aperture
    assert isinstance(aperture, HexSegmentedPupil)
    assert len(aperture.centres) == 7
    mask = result.retrieval.mask
    in_waves = result.reference / result.case.wavelength
    levels = np.array([0.0, 0.25, -0.25, 0.5, -0.5])
    on_segments = in_waves[mask]
    nearest = levels[np.abs(on_segments[:, None] - levels[None, :]).argmin(axis=1)]
    np.testing.assert_allclose(on_segments, nearest, rtol=0, atol=1e-12)
    assert set(np.round(on_segments * 4).astype(int)) == {-2, -1, 0, 1, 2}

    # Each segment at its published piston: sample the map at the segment centres, found by
    # direction (y up, clockwise from the +y axis), not by the code's own ordering.
    pitch = aperture.pitch
    clockwise_from_y = {90: 0.5, 30: 0.25, -30: -0.25, -90: -0.5, -150: -0.25, 150: 0.25}
    points = [(0.0, 0.0, 0.0)] + [
        (pitch * math.cos(math.radians(a)), pitch * math.sin(math.radians(a)), piston)
        for a, piston in clockwise_from_y.items()
    ]
    for px, py, piston in points:
        column = int(np.abs(result.retrieval.x - px).argmin())
        row = int(np.abs(result.retrieval.y - py).argmin())
        assert mask[row, column], (px, py)
        assert in_waves[row, column] == pytest.approx(piston, abs=1e-12), (px, py)
    # In particular the +y segment is at +lambda/2.
    row = int(np.abs(result.retrieval.y - pitch).argmin())
    column = int(np.abs(result.retrieval.x).argmin())
    assert result.retrieval.y[row] > 0
    assert in_waves[row, column] == pytest.approx(0.5, abs=1e-12)


def test_case3_mask_excludes_the_segment_gaps(results):
    result = results[3]
    x, y = result.retrieval.x[None, :], result.retrieval.y[:, None]
    inside_disk = x**2 + y**2 <= result.input.aperture.outer_radius**2
    gaps = inside_disk & ~result.retrieval.mask
    assert gaps.any()
    assert np.all(result.reference[gaps] == 0)


@pytest.mark.parametrize("number", [2, 4])
def test_large_defects_are_unwrapped(results, number):
    """The paper had to unwrap cases 2 and 4 (more than one wave PTV)."""
    assert results[number].retrieval.unwrap in ("quality", "least-squares")


# --- the retriever never sees the truth -----------------------------------------------------


@pytest.mark.parametrize("number", [1, 2, 3, 4])
def test_retrieval_from_the_frame_alone(results, number):
    result = results[number]
    assert result.frame.extra == {}
    again = Retriever.for_frame(result.frame, support=result.input.aperture).retrieve(result.frame)
    np.testing.assert_array_equal(again.mask, result.retrieval.mask)
    np.testing.assert_array_equal(again.wfe, result.retrieval.wfe)  # NaN outside both
    assert again.unwrap == result.retrieval.unwrap


def test_retriever_receives_only_the_frame_and_the_support(monkeypatch):
    calls = []

    class Spy(Retriever):
        @classmethod
        def for_frame(cls, frame, **options):
            calls.append(("for_frame", (frame,), options))
            return super().for_frame(frame, **options)

        @classmethod
        def for_frames(cls, frames, steps, method, **options):
            calls.append(("for_frames", (frames, steps, method), options))
            return super().for_frames(frames, steps, method, **options)

        def retrieve(self, *args, **kwargs):
            calls.append(("retrieve", args, kwargs))
            return super().retrieve(*args, **kwargs)

    monkeypatch.setattr(paper, "Retriever", Spy)
    result = paper.run_case(paper.CASES[0])
    names = [name for name, _, _ in calls]
    assert names == ["for_frame", "retrieve"]
    _, (frame,), options = calls[0]
    assert isinstance(frame, Frame) and frame is result.frame
    assert set(options) <= {"support", "unwrap"}
    assert options["support"] is result.input.aperture
    _, args, kwargs = calls[1]
    assert kwargs == {}
    assert len(args) == 1 and args[0] is result.frame

    # The phase-shift methods get the four stepped frames and their steps, and the support.
    calls.clear()
    result = paper.run_case(paper.CASES[0], methods=("phase-shift",))
    assert [name for name, _, _ in calls] == ["for_frame", "retrieve", "for_frames", "retrieve"]
    _, (frames, steps, method), options = calls[2]
    assert method == "phase-shift" and steps == (0.0, math.pi / 2, math.pi, 3 * math.pi / 2)
    assert all(isinstance(f, Frame) and f.extra == {} for f in frames) and len(frames) == 4
    np.testing.assert_array_equal(frames[0].data, result.frame.data)  # step 0: the frame
    assert set(options) <= {"support", "unwrap"}
    assert options["support"] is result.input.aperture
    assert calls[3][1] == (frames,) and calls[3][2] == {}


# --- the other retrieval methods on the same cases ------------------------------------------


EXTRA = tuple(paper.EXTRA_METHODS)


@pytest.fixture(scope="module")
def case1_every_method():
    """Case 1 retrieved by the plain method and by each extra method (a few seconds)."""
    return paper.run_case(paper.CASES[0], methods=EXTRA)


def rms_waves(retrieval, reference, wavelength, radius=None):
    """RMS of retrieved minus true WFE (piston removed) over the support, or inside ``radius``."""
    x, y = retrieval.x[None, :], retrieval.y[:, None]
    inside = retrieval.mask.copy()
    if radius is not None:
        inside &= x**2 + y**2 <= radius**2
    difference = retrieval.wfe[inside] - reference[inside]
    return float(np.std(difference - difference.mean())) / wavelength


def test_every_method_is_at_least_as_good_as_the_plain_one_inside_r_minus_r(case1_every_method):
    result = case1_every_method
    assert list(result.extra) == list(EXTRA)
    case = result.case
    inner = case.geometry.pupil_radius - case.geometry.reference_radius  # R - r
    plain = rms_waves(result.retrieval, result.reference, case.wavelength, inner)
    for method, solved in result.extra.items():
        # The method's own map: a fallback would be the plain map, as good by construction.
        assert solved.retrieval.method == method and not solved.retrieval.fell_back
        ours = rms_waves(solved.retrieval, solved.reference, case.wavelength, inner)
        # Measured (waves RMS): plain 3.5e-4, phase-shift the same, both deconvolutions 2.0e-4.
        assert ours <= plain * (1 + 1e-3), (method, ours, plain)


def test_phase_shifting_alone_keeps_the_rim_error_that_the_deconvolution_removes(
    case1_every_method,
):
    result = case1_every_method
    lam = result.case.wavelength
    plain = rms_waves(result.retrieval, result.reference, lam)
    shifted = result.extra["phase-shift"]
    # B = 1 m > 3R + r: the stepped set reads the same lobe as one frame (eq. 16's r-blur at
    # the rim included), so the same map to single-precision rounding (measured 3e-7 waves).
    np.testing.assert_array_equal(shifted.retrieval.mask, result.retrieval.mask)
    gap = np.abs(shifted.retrieval.wfe - result.retrieval.wfe)[result.retrieval.mask].max()
    assert gap < 1e-5 * lam
    assert rms_waves(shifted.retrieval, shifted.reference, lam) == pytest.approx(plain, rel=1e-3)
    assert plain > 0.015  # the rim error: 0.019 waves, 55 times its value inside R - r
    for method in ("deconvolve", "phase-shift-deconvolve"):
        solved = result.extra[method]
        # Eq. 15 solved: no rim error; what is left is the solver's stopping rule, tolerance
        # 2.5e-3 for about lambda/3500 (docs/methods.md 2.4); measured lambda/5000 both.
        whole = rms_waves(solved.retrieval, solved.reference, lam)
        assert whole < 1 / 3500, method
        assert solved.comparison.difference_rms / lam == pytest.approx(whole, rel=0.05)


def test_an_unknown_extra_method_is_named():
    with pytest.raises(ValueError, match=r"methods must be among \('deconvolve', .* got 'plain'"):
        paper.run_case(paper.CASES[0], methods=("plain",))


def test_each_extra_method_has_its_rows_caption_and_json_key(case1_every_method):
    results = [case1_every_method]
    caption = paper.format_caption(results).splitlines()
    assert caption[1:] == [
        "DECONVOLVED DIFF: the same frames retrieved by solving eq. 15 (no paper figure)",
        "PHASE-SHIFT DIFF: four frames, reference arm stepped by 0, pi/2, pi, 3pi/2 (no paper "
        "figure)",
        "PS+DECONV DIFF: the four stepped frames, eq. 15 solved (no paper figure)",
    ]
    lines = paper.format_table(results).splitlines()
    entry = paper.results_json(results)["cases"][0]
    lam = case1_every_method.case.wavelength
    keys = ("tiwfs_deconvolved", "tiwfs_phase_shift", "tiwfs_phase_shift_deconvolved")
    labels = ("DECONVOLVED DIFF", "PHASE-SHIFT DIFF", "PS+DECONV DIFF")
    for method, key, label in zip(EXTRA, keys, labels, strict=True):
        waves_of = case1_every_method.extra[method].comparison.in_waves(lam)
        # The figures, and what made the map: the method itself (nothing fell back here).
        assert entry[key] == {**waves_of, "method": method, "fell_back": False}
        rows = [line for line in lines if line.startswith(label)]
        assert [row.split()[-3:] for row in rows] == [
            ["-", "|", f"{waves_of['difference_ptv']:.5f}"],
            ["-", "|", f"{waves_of['difference_rms']:.5f}"],
        ]
    assert json.loads(json.dumps(paper.results_json(results))) == paper.results_json(results)


# --- outputs ---------------------------------------------------------------------------------


def test_results_json(results):
    ordered = [results[k] for k in sorted(results)]
    table = paper.results_json(ordered)
    assert json.loads(json.dumps(table)) == table  # plain JSON types only
    assert table["parameters"] == SECTION_3
    assert [c["case"] for c in table["cases"]] == [1, 2, 3, 4]
    for entry, result in zip(table["cases"], ordered, strict=True):
        assert set(entry["tiwfs"]) == set(KEYS)
        for key in KEYS:
            assert entry["tiwfs"][key] == pytest.approx(waves(result)[key], rel=1e-12)
        assert entry["paper"] == TABLE_1[entry["case"]]
        samples, wavelength, reference_diameter = TABLE_1_INPUTS[entry["case"]]
        assert entry["pupil_samples"] == samples
        assert entry["wavelength_m"] == pytest.approx(wavelength)
        assert entry["reference_diameter_m"] == pytest.approx(reference_diameter)
        assert entry["method"] == "plain"
        assert entry["unwrap"] == result.retrieval.unwrap
        assert entry["input"] == result.input.note


def test_write_table1_writes_the_json_table_and_each_cases_figures(results, tmp_path):
    ordered = [results[k] for k in sorted(results)]
    table, figures = paper.write_table1(ordered, tmp_path / "bare", figures=False)
    assert table == paper.results_json(ordered)
    assert json.loads((tmp_path / "bare" / "table1.json").read_text()) == table
    assert figures == []
    _, figures = paper.write_table1([results[1]], tmp_path / "one")
    assert [path.name for path in figures] == [
        "case1_psf.png",
        "case1_mtf.png",
        "case1_strip.png",
        "case1_cross_section.png",
    ]
    assert all(path.stat().st_size > 0 for path in figures)


def test_format_caption_says_what_the_columns_and_extra_rows_are(results):
    ordered = [results[k] for k in sorted(results)]
    assert paper.format_caption(ordered) == (
        "Henault 2005, Table 1: paper | tiwfs (plain crossed-OTF retrieval, from frames)"
    )
    solved = [
        dataclasses.replace(
            r, extra={"deconvolve": paper.MethodResult(r.retrieval, r.reference, r.comparison)}
        )
        for r in ordered
    ]
    second = paper.format_caption(solved).splitlines()[1]
    assert second.startswith("DECONVOLVED DIFF: the same frames retrieved by solving eq. 15")


PAIR = re.compile(r"(-?\d+\.\d+) \| (-?\d+\.\d+)")


def test_format_table_pairs_paper_and_tiwfs_on_every_row(results):
    ordered = [results[k] for k in sorted(results)]
    text = paper.format_table(ordered)
    lines = text.splitlines()
    assert lines[1].count("paper | tiwfs") == 4
    for number in (1, 2, 3, 4):
        assert f"Case {number}" in lines[0]
    rows = [line for line in lines if len(PAIR.findall(line)) == 4]
    assert len(rows) == len(KEYS)
    labels = [
        "REFERENCE WFE",
        "RMS",
        "RETRIEVED WFE",
        "RMS",
        "DIFFERENCE MAP",
        "RMS",
        "ERROR RATIO (%)",
        "RMS",
    ]
    for line, key, label in zip(rows, KEYS, labels, strict=True):
        assert label in line
        digits = 1 if key.startswith("ratio") else 3
        for (theirs, ours), result in zip(PAIR.findall(line), ordered, strict=True):
            assert theirs == f"{TABLE_1[result.case.number][key]:.{digits}f}", (key, line)
            assert ours == f"{waves(result)[key]:.{digits}f}", (key, line)
    for result in ordered:
        assert f"Case {result.case.number} input: {result.input.note}" in text
