"""The deconvolution on frames its model did not make (issue 14), and its guard.

The frames come from :mod:`instrument_frames` (continuous disks integrated on a fine grid,
binned or propagated by a matrix Fourier transform written there) and from the library's own
simulator with grey edges; the geometry is ``tiwfs simulate``'s default (lambda = 1 um,
D = 0.5 m, d = 0.05 m, B = 1 m, 129 pupil pixels on a 1024 frame) with the issue's Zernike mix.
Errors are RMS over the pupil (full) and inside ``R - r`` (inner), in waves, piston removed.
"""

import warnings

import numpy as np
import pytest
from instrument_frames import TERMS, full_and_inner, instrument_frame, zernike_opd
from scipy.special import j1

from tiwfs.optics.io.frame import Frame
from tiwfs.optics.propagation.forward import ForwardModel
from tiwfs.optics.propagation.imaging import psf
from tiwfs.optics.propagation.two_arm import two_arm_pupil
from tiwfs.optics.pupil.sampling import Geometry, Sampling
from tiwfs.optics.pupil.zernike import synthesize
from tiwfs.optics.retrieval.instrument_model import inner_region
from tiwfs.optics.retrieval.reference.calibration import calibrate_reference
from tiwfs.optics.retrieval.retriever import DeconvolutionWarning, HeaderGeometryWarning, Retriever

WAVELENGTH, FOCAL = 1e-6, 5.0
RADIUS, REF_RADIUS, BASELINE = 0.25, 0.025, 1.0
PIXEL = 2 * RADIUS / 128
GEOMETRY = Geometry(RADIUS, REF_RADIUS, BASELINE)
SAMPLING = Sampling.from_pupil_pixel(1024, WAVELENGTH, FOCAL, PIXEL)
AXIS = (512.37, 511.71)  # the optical axis between pixels (y, x)
opd = zernike_opd(TERMS, WAVELENGTH, RADIUS)


def errors(result):
    """(full, inner) RMS error in waves (:func:`instrument_frames.full_and_inner`)."""
    return full_and_inner(result, opd, RADIUS, REF_RADIUS, WAVELENGTH)


def retrieve(frame, method="deconvolve", axis=None, **settings):
    retriever = Retriever(GEOMETRY, SAMPLING, method, optical_axis=axis, **settings)
    return retriever, retriever.retrieve(frame)


@pytest.fixture(scope="module")
def frames():
    grey = psf(two_arm_pupil(1024, PIXEL, GEOMETRY, main_opd=opd, oversample=8), SAMPLING)
    return {
        "grey": (grey.astype(np.float64), None),
        "binned": (instrument_frame(GEOMETRY, SAMPLING, opd, "binned", fine=3), None),
        "finite": (instrument_frame(GEOMETRY, SAMPLING, opd, "finite", 3, AXIS), AXIS),
    }


def test_the_helpers_mft_is_the_analytic_far_field_of_two_disks():
    # Flat arms: E(f) = pi R^2 2 J1(2 pi R f) / (2 pi R f) + the same for r, times exp(-2 pi i
    # f B), in units of fine pixels; the frame is |E|^2 on the detector's frequencies.
    fine = 3
    frame = instrument_frame(GEOMETRY, SAMPLING, None, "finite", fine, AXIS)
    n, step = SAMPLING.n, PIXEL / fine
    fy = (np.arange(n) - AXIS[0])[:, None] / (n * PIXEL)
    fx = (np.arange(n) - AXIS[1])[None, :] / (n * PIXEL)
    f = np.hypot(fx, fy)

    def disk(radius):
        v = 2 * np.pi * radius * np.maximum(f, 1e-12)
        return np.pi * radius**2 / step**2 * 2 * j1(v) / v

    field = disk(RADIUS) + disk(REF_RADIUS) * np.exp(-2j * np.pi * fx * BASELINE)
    truth = np.abs(field) ** 2
    assert np.abs(frame - truth).max() < 2e-4 * truth.max()


@pytest.mark.parametrize("name", ["grey", "binned", "finite"])
def test_frames_the_model_did_not_make_are_retrieved_to_lambda_over_300(frames, name):
    frame, axis = frames[name]
    retriever, solved = retrieve(frame, axis=axis)
    _, plain = retrieve(frame, "plain", axis=axis)
    full, inner = errors(solved)
    # Measured: 0.0008, 0.0009 and 0.0013 waves (plain: 0.020 full, 0.0039 inner).
    assert full < 1 / 300
    assert inner < errors(plain)[1]
    # The periodic transforms of a continuous pupil take the exact-area model, the finite
    # detector the band-limited one (0.0031 waves in the exact-area model).
    expected = "band" if name == "finite" else "exact"
    assert retriever.solver.model.sampling == expected
    assert not solved.fell_back and solved.data_residual < 1e-2 * solved.plain_residual


def test_a_tapered_finite_detector_frame_is_retrieved_better(frames):
    # The taper's blur of the lobe is part of the model: in the exact-area model it cuts the
    # finite detector's error by a third (measured 0.0021 against 0.0031 waves); the
    # band-limited model, which the frame chooses, needs it less (0.0012 against 0.0013).
    frame, axis = frames["finite"]
    # The solve's own maps: the interior's inversion, the same for both, is left out.
    exact = {"oversample": "exact", "self_calibration": False, "interior": False}
    bare = errors(retrieve(frame, axis=axis, apodization=0.0, **exact)[1])[0]
    tapered = errors(retrieve(frame, axis=axis, apodization=0.5, **exact)[1])[0]
    assert tapered < 0.8 * bare
    band = errors(retrieve(frame, axis=axis, apodization=0.0, interior=False)[1])[0]
    band_tapered = errors(retrieve(frame, axis=axis, apodization=0.5, interior=False)[1])[0]
    assert band_tapered < band < 0.5 * bare
    # The default (apodization="auto") sees this detector's truncation and tapers.
    _, automatic = retrieve(frame, axis=axis, interior=False)
    assert automatic.apodization == 0.5 and errors(automatic)[0] == band_tapered


def test_binary_frames_keep_the_pixel_centre_model_with_and_without_a_taper():
    frame = psf(two_arm_pupil(1024, PIXEL, GEOMETRY, main_opd=opd), SAMPLING).astype(float)
    for settings in ({}, {"apodization": 0.5}):
        retriever, solved = retrieve(frame, **settings)
        assert retriever.solver.model.sampling == 1
        # Measured 0.0002 and 0.0004 waves.
        assert errors(solved)[0] < 1 / 1000


@pytest.fixture(scope="module")
def mismatched():
    """Frame (d): the true reference hole is 2 % larger than nominal and 0.2 pixel off along
    x; and its plain map."""
    data = instrument_frame(GEOMETRY, SAMPLING, opd, "binned", 3, None, 1.02, (0.2, 0.0))
    return data, retrieve(data, "plain")[1]


#: PCG settings run far past the default's cap (80) and tolerance (2.5e-3): the solve's
#: field is then the least squares' (its inner error still grows 0.0090 -> 0.0094 waves from
#: 400 to 2000 iterations), not one the cap stopped early.
LONG_SOLVE = {"max_iterations": 400, "tolerance": 1e-5}


@pytest.mark.parametrize("solve", [{}, LONG_SOLVE], ids=["default", "long"])
def test_a_mismatched_reference_is_calibrated_to_the_acceptance(mismatched, solve):
    data, plain = mismatched
    # The self-calibration (the default) fits both: measured 0.19990 pixel and +1.991 %,
    # 0.0009 / 0.0007 waves (0.0008 / 0.0007 with the long solve).
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        warnings.simplefilter("error", DeconvolutionWarning)
        _, fitted = retrieve(data, **solve)
    # The fitted radius sits on the 2 % beyond which the retriever names the card: +1.991 %
    # (default) is not named, +2.0000 % (long solve) is, as REFDIAM with both values.
    named = [str(w.message) for w in caught if issubclass(w.category, HeaderGeometryWarning)]
    assert all("REFDIAM: header 0.05 m, fitted" in message for message in named)
    fit = fitted.calibration.parameters
    assert fit.shift_x == pytest.approx(0.2, abs=0.01) and abs(fit.shift_y) < 0.01
    assert fit.radius_percent == pytest.approx(2.0, abs=0.05)
    full, inner = errors(fitted)
    # Issue 22's acceptance: lambda/300 over the pupil, 0.003 waves inside R - r, below plain.
    assert full < 1 / 300 and inner < 3e-3
    assert full < errors(plain)[0] and inner < errors(plain)[1]


@pytest.mark.parametrize("iterations", [40, 80, 400])
def test_a_mismatched_reference_needs_the_calibration_inside_r_minus_r(mismatched, iterations):
    # Without the self-calibration the deconvolution beats plain over the pupil (0.0057 to
    # 0.0086 against 0.020 waves) but not inside R - r: 0.0058, 0.0070 and 0.0090 waves
    # after 40, 80 (the default cap) and 400 iterations, against plain's 0.0050; the longer
    # the solve, the more the wrong kernel's near-zeros amplify.  Its misfit (8.5e-4, 10x the
    # right model's) is seen; whatever the guard decides, the map it returns must not be
    # worse than plain's inside R - r by more than the margin the guard allows there
    # (inner_tolerance, 0.002 waves), and must say what it is.  A quarter of that margin is
    # left to the guard's estimates, which judge from the data alone (plain's error inside
    # R - r, 0.0050 waves, is estimated as 0.0045): maps at the margin may go either way.
    data, plain = mismatched
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", DeconvolutionWarning)
        _, nominal = retrieve(
            data, self_calibration=False, max_iterations=iterations, tolerance=1e-5
        )
    verdict = nominal.acceptance
    assert nominal.data_residual > 5 * 9.4e-5 and verdict.misfit > 5 * 9.4e-5
    tolerance = verdict.inner_tolerance
    assert errors(nominal)[1] <= errors(plain)[1] + 1.25 * tolerance
    assert nominal.method == ("plain" if nominal.fell_back else "deconvolve")
    if iterations == LONG_SOLVE["max_iterations"]:
        # The least-squares map, twice the margin worse than plain inside R - r, is refused.
        assert nominal.fell_back and errors(nominal) == pytest.approx(errors(plain))


def test_calibrate_reference_recovers_the_mismatched_reference(mismatched):
    data, plain = mismatched
    frame = Frame(data.astype(np.float32), WAVELENGTH, FOCAL, SAMPLING.pixel_pitch, GEOMETRY)
    calibration = calibrate_reference(frame, max_steps=4)
    assert calibration.geometry.reference_radius == pytest.approx(1.02 * REF_RADIUS, rel=1e-3)
    with warnings.catch_warnings():
        warnings.simplefilter("error", DeconvolutionWarning)
        calibrated = calibration.retriever(frame).retrieve(frame)
    full, inner = errors(calibrated)
    # Measured: 0.0009 full, 0.0007 inner (plain: 0.020, 0.0050).
    assert full < 1 / 300 and inner < errors(plain)[1]


def test_the_guard_returns_the_plain_map_on_a_layout_the_model_does_not_fit():
    # A reference arm with 0.1 wave RMS of defocus: the flat-reference model cannot fit it
    # (kept, the deconvolution would err by 0.097 waves; plain: 0.018).
    def defocus(x, y):
        return synthesize({4: 0.1 * WAVELENGTH}, x, y, REF_RADIUS)

    pupil = two_arm_pupil(1024, PIXEL, GEOMETRY, main_opd=opd, reference_opd=defocus)
    frame = psf(pupil, SAMPLING).astype(float)
    _, plain = retrieve(frame, "plain")
    # The fit cannot explain it either (misfit 0.0089 against the header's 0.014): not kept,
    # and the header's kernel misfitting the frame is said, naming the cards.
    with (
        pytest.warns(DeconvolutionWarning, match="calibrate"),
        pytest.warns(HeaderGeometryWarning, match="not kept"),
    ):
        _, guarded = retrieve(frame)
    assert guarded.fell_back and guarded.data_residual < guarded.plain_residual
    assert errors(guarded) == pytest.approx(errors(plain))  # the plain map, on a wider lag grid


def test_the_guard_returns_the_plain_map_when_the_deconvolution_fits_no_better():
    frame = psf(two_arm_pupil(1024, PIXEL, GEOMETRY, main_opd=opd), SAMPLING).astype(float)
    _, plain = retrieve(frame, "plain")
    # A Tikhonov weight a thousand times the kernel's gain shrinks the field towards zero.
    with pytest.warns(DeconvolutionWarning, match="does not fit this frame"):
        _, damped = retrieve(frame, regularization=1e3)
    assert damped.fell_back and damped.data_residual >= damped.plain_residual
    assert damped.method == "plain" and damped.requested_method == "deconvolve"
    assert errors(damped) == pytest.approx(errors(plain))


def test_the_wiener_weight_ignores_the_central_term_when_the_baseline_is_along_y():
    # The lobe's columns cross the central term when B lies along y: those rows hold light,
    # not noise.  A noiseless frame must get the rounding-level weight either way.
    for angle in (0.0, np.pi / 2):
        geometry = Geometry(RADIUS, REF_RADIUS, BASELINE, angle)
        frame = psf(two_arm_pupil(1024, PIXEL, geometry, main_opd=opd), SAMPLING)
        retriever = Retriever(geometry, SAMPLING, "deconvolve")
        retriever.retrieve(frame.astype(float))
        assert retriever.solver.last_regularization < 1e-9


def test_phase_shift_deconvolve_on_a_grey_edged_cube():
    geometry = Geometry(RADIUS, REF_RADIUS, 0.6)
    steps = np.array([0.0, 0.5, 1.0, 1.5]) * np.pi
    pupil = two_arm_pupil(1024, PIXEL, geometry, main_opd=opd, oversample=4)
    cube = np.stack(ForwardModel(SAMPLING).images(pupil, steps)).astype(np.float64)
    results = {
        method: Retriever(geometry, SAMPLING, method, steps=steps).retrieve(cube)
        for method in ("phase-shift", "phase-shift-deconvolve")
    }
    full, inner = errors(results["phase-shift-deconvolve"])
    assert full < 1 / 300 and inner < errors(results["phase-shift"])[1]


def test_the_guards_inner_region_is_the_disk_of_radius_r_minus_r():
    # Analytic: the points of a disk of radius R farther than r from its edge fill the disk
    # of radius R - r; on 3.9 mm pixels the count matches its area to a ring of one pixel.
    coordinates = (np.arange(160) - 80) * PIXEL
    mask = np.hypot(coordinates[None, :], coordinates[:, None]) <= RADIUS
    inner = inner_region(mask, PIXEL, REF_RADIUS)
    area = inner.sum() * PIXEL**2
    ring = 2 * np.pi * (RADIUS - REF_RADIUS) * PIXEL
    assert abs(area - np.pi * (RADIUS - REF_RADIUS) ** 2) < ring
    assert not inner[80, 80 + round((RADIUS - REF_RADIUS) / PIXEL) + 2]
    # A support that is mostly rim (a thin annulus here) is judged as a whole.
    annulus = mask & (np.hypot(coordinates[None, :], coordinates[:, None]) > RADIUS - REF_RADIUS)
    assert np.array_equal(inner_region(annulus, PIXEL, REF_RADIUS), annulus)
