"""The deconvolution's acceptance guard against the truth, on noisy grey-edge frames.

The frames are ``tiwfs simulate --oversample 8`` frames (the user's path: its default
geometry, 129 pupil pixels on 1024, the full detector with read noise and pixel integration,
a full well and ADC that do not saturate), one Noll term of 0.1 wave RMS each, 1e6 to 1e10
photons, seeded: six of the 24 frames of benchmarks/bench_guard.py's table (docs/methods.md
§2.5), one per photon count and two at 1e9, where the outcome depends on the aberration.
Errors are RMS against the analytic input over the pupil (full) and inside ``R - r``
(inner), piston removed.  The guard sees the frame only; here its decision is
checked against the true errors of both maps:

- a deconvolved map better than plain over the pupil and not worse inside ``R - r`` by more
  than the guard's :attr:`~tiwfs.optics.retrieval.acceptance.AcceptanceGuard.inner_tolerance`
  is never discarded;
- one worse than plain inside ``R - r`` by more than that is never kept.
"""

import contextlib
import io
import warnings

import pytest
from instrument_frames import full_and_inner

from tiwfs.analysis.cli import main
from tiwfs.optics.io.fits_io import read_frame
from tiwfs.optics.pupil.zernike import synthesize
from tiwfs.optics.retrieval.acceptance import AcceptanceGuard
from tiwfs.optics.retrieval.retriever import (
    DeconvolutionWarning,
    Retriever,
    field_to_retrieval,
)

#: (photons, Noll, regularization) and the outcome measured (benchmarks/bench_guard.py's
#: table): with the default ("auto") kept, and 2.5x better than plain at 1e6; at 1e7 on
#: Noll 4 the discrepancy rule's map, 1.33x better than plain, kept (its error estimated
#: 0.0073 waves, true 0.0063, against plain's 0.0084; before the bootstrap stopped counting
#: the noise twice, 0.0091 and discarded); kept and 2.8 to 4.2x better than plain over the
#: pupil from 1e8 to 1e10.  With the Wiener weight the map at 1e8 on Noll 4 is worse than
#: plain (0.0141 waves inside R - r against 0.0012) and must be discarded.
FRAMES = (
    (1e6, 11, "auto"),
    (1e7, 4, "auto"),
    (1e8, 7, "auto"),
    (1e9, 5, "auto"),
    (1e9, 7, "auto"),
    (1e10, 4, "auto"),
    (1e8, 4, "wiener"),
)
AMPLITUDE = 0.1  # waves RMS


def _frame(tmp_path, photons, noll, seed=1):
    path = tmp_path / f"grey_{photons:g}_{noll}.fits"
    gain = max(1.0, photons / 1e9)  # e-/ADU: 24 bits hold the brightest pixel at 1e10
    args = ["simulate", "--out", str(path), "--zernike", f"{noll}={AMPLITUDE}"]
    args += ["--oversample", "8", "--photons", f"{photons:g}", "--seed", str(seed)]
    args += ["--full-well", "1e12", "--adc-bits", "24", "--gain", f"{gain:g}"]
    with contextlib.redirect_stdout(io.StringIO()):
        assert main(args) == 0
    return read_frame(path)


def _errors(result, frame, noll):
    geometry, wavelength = frame.geometry, frame.sampling.wavelength

    def opd(x, y):
        return synthesize({noll: AMPLITUDE * wavelength}, x, y, geometry.pupil_radius)

    radii = geometry.pupil_radius, geometry.reference_radius
    return full_and_inner(result, opd, *radii, wavelength)


def _judged(frame, **settings):
    """The guarded retrieval, and the deconvolved map the guard judged (kept or not): the
    solve's own, without the interior's smooth-phase inversion (which the guard does not
    judge)."""
    settings = {"interior": False, **settings}
    retriever = Retriever.for_frame(frame, "deconvolve", unwrap="none", **settings)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", DeconvolutionWarning)
        guarded = retriever.retrieve(frame)
    spectrum, total = retriever.spectrum(frame)
    lobe = retriever.lobe_from_spectrum(spectrum, total)
    solver = retriever.solver
    field = solver.field(lobe, retriever.fringe_check(spectrum, total, lobe, frame))
    wavelength = frame.sampling.wavelength
    deconvolved = field_to_retrieval(
        field, solver.mask, solver.x, solver.y, wavelength, "deconvolve", "none"
    )
    return guarded, deconvolved


@pytest.fixture(scope="module")
def table(tmp_path_factory):
    tmp_path = tmp_path_factory.mktemp("grey")
    rows = []
    for photons, noll, regularization in FRAMES:
        frame = _frame(tmp_path, photons, noll)
        plain = Retriever.for_frame(frame, "plain", unwrap="none").retrieve(frame)
        guarded, deconvolved = _judged(frame, regularization=regularization)
        errors = _errors(plain, frame, noll), _errors(deconvolved, frame, noll)
        rows.append((photons, noll, *errors, guarded))
    return rows


def test_no_worse_map_is_kept_and_no_better_one_discarded(table):
    # A map worse than plain inside R - r is never kept; one better over the support and
    # not worse inside R - r (by more than the tolerance) is never discarded.
    tolerance = AcceptanceGuard.inner_tolerance
    wrong = []
    for photons, noll, plain, deconvolved, guarded in table:
        better = deconvolved[0] < plain[0] and deconvolved[1] <= plain[1] + tolerance
        worse = deconvolved[1] > plain[1] + tolerance
        if (better and guarded.fell_back) or (worse and not guarded.fell_back):
            wrong.append((photons, noll, plain, deconvolved, guarded.acceptance.reason))
    assert wrong == []
    # Both outcomes occur (measured: fell back on the Wiener map, kept otherwise).
    outcomes = [guarded.fell_back for *_, guarded in table]
    assert outcomes.count(True) >= 1 and outcomes.count(False) >= 4


@pytest.mark.parametrize("seed", [1, 2, 3, 4])
def test_the_bootstrap_does_not_count_the_frame_noise_twice(tmp_path, seed):
    # The discrepancy rule's map at 1e7 photons on Noll 4: its error is its noise (0.005 to
    # 0.007 waves; 0.0019 noiseless at the same weight).  A bootstrap that takes the noisy
    # solution for the truth and regularises it again counts its noise twice: estimated
    # 0.0091 / 0.0063 / 0.0088 / 0.0057 against 0.0063 / 0.0053 / 0.0071 / 0.0068 true, two
    # of the four maps (better than plain: 0.0084 / 0.0077 / 0.0098 / 0.0097) discarded.
    frame = _frame(tmp_path, 1e7, 4, seed)
    guarded, deconvolved = _judged(frame, regularization="discrepancy")
    truth = _errors(deconvolved, frame, 4)[0]
    assert guarded.acceptance.deconvolved_error[0] == pytest.approx(truth, rel=0.3)
    assert not guarded.fell_back


def test_the_outcome_is_recorded_in_the_retrieval(table):
    for *_, guarded in table:
        verdict = guarded.acceptance
        assert guarded.requested_method == "deconvolve"
        assert guarded.method == ("plain" if guarded.fell_back else "deconvolve")
        assert verdict.kept == (not guarded.fell_back)
        assert verdict.outcome == ("fell back" if guarded.fell_back else "kept")
        # The frame's noise was measured (none of these frames is noiseless).
        assert verdict.noise_residual > 1e-4 and verdict.noise_floor > 0


def test_the_estimated_errors_follow_the_true_ones_where_the_noise_dominates(tmp_path):
    # At 1e8 photons the Wiener-weighted map's error is its amplified noise (measured 0.013
    # waves against 0.0012 noiseless): the bootstrap must see it within 30 %.  (The default
    # keeps the discrepancy rule's map there, 0.0043 waves, whose regularisation bias the
    # bootstrap sees only in part: estimated 0.0026; RegularizationRules.rule_margin.)
    frame = _frame(tmp_path, 1e8, 7)
    guarded, deconvolved = _judged(frame, regularization="wiener")
    assert guarded.acceptance.rule == "wiener"
    estimate = guarded.acceptance.deconvolved_error[0]
    assert estimate == pytest.approx(_errors(deconvolved, frame, 7)[0], rel=0.3)


@pytest.mark.parametrize("noll", [4, 5])
def test_noiseless_grey_frames_keep_the_deconvolution_at_lambda_over_300(tmp_path, noll):
    # The acceptance for our grey-edge frames.  Their noise is the single-precision
    # rounding: the guard judges the model's misfit alone (measured 7e-5 to 1.1e-4).  Noll 5
    # is the frame the earlier guard discarded; Noll 7 and 11 are kept alike (the table).
    path = tmp_path / "grey.fits"
    args = ["simulate", "--out", str(path), "--zernike", f"{noll}={AMPLITUDE}"]
    with contextlib.redirect_stdout(io.StringIO()):
        assert main([*args, "--oversample", "8"]) == 0
    frame = read_frame(path)
    with warnings.catch_warnings():
        warnings.simplefilter("error", DeconvolutionWarning)
        result = Retriever.for_frame(frame, "deconvolve", unwrap="none").retrieve(frame)
    assert result.acceptance.noise_residual < AcceptanceGuard.rounding_noise
    assert result.acceptance.misfit > 0 and not result.fell_back
    assert _errors(result, frame, noll)[0] < 1 / 300


@pytest.mark.parametrize(
    ("oversample", "model", "kernel"),
    [("1", "pixel-centre", "header"), ("8", "exact-area", "fitted")],
)
def test_the_record_names_the_model_that_describes_our_frames(tmp_path, oversample, model, kernel):
    # Our simulator transforms its pupil grid periodically: pixel-centre transmissions
    # (oversample 1) are the pixel-centre model with the header's disk; grey pixel-area
    # edges (oversample 8) are the exact-area model, whose disk the self-calibration fits.
    # (A finite detector's band-limited model: tests/optics/retrieval/test_hcipy_frames.py.)
    path = tmp_path / "f.fits"
    args = ["simulate", "--out", str(path), "--n", "512", "--pupil-samples", "96"]
    with contextlib.redirect_stdout(io.StringIO()):
        assert main([*args, "--oversample", oversample, "--zernike", "4=0.1"]) == 0
    frame = read_frame(path)
    guarded, _ = _judged(frame)
    assert not guarded.fell_back
    assert (guarded.acceptance.reference_model, guarded.acceptance.kernel) == (model, kernel)
    assert (guarded.calibration is not None) == (kernel == "fitted")
    assert guarded.acceptance.summary()["reference_model"] == model


@pytest.mark.parametrize("photons", [1e9, 1e10])
def test_where_the_regularisation_bias_dominates_the_estimate_falls_short_by_at_most_2_5(
    tmp_path, photons
):
    # Bright frames, Noll 4, the discrepancy rule: the map's error is mostly its bias.  The
    # bootstrap's subtraction estimates (M - I) M x, not the bias (M - I) x, so it misses
    # the strongly damped modes' share (docs/methods.md §2.5, step 2): measured 0.53 and
    # 0.47 of the true error.  The map is still kept rightly, plain being 3 to 4x worse.
    frame = _frame(tmp_path, photons, 4)
    guarded, deconvolved = _judged(frame, regularization="discrepancy")
    truth = _errors(deconvolved, frame, 4)[0]
    plain = Retriever.for_frame(frame, "plain", unwrap="none").retrieve(frame)
    estimate = guarded.acceptance.deconvolved_error[0]
    assert truth / 2.5 < estimate < truth
    assert not guarded.fell_back and truth < _errors(plain, frame, 4)[0] / 2
