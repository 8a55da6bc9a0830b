"""Phase-shifting crossed-OTF retrieval against the forward model and a known Zernike WFE.

Set-up: a 256 x 256 frame whose OTF pixel is 1 cm in pupil coordinates, R = 20 px, r = 2 px.
A reference phase step delta is simulated independently of the retriever, by the forward
model (``ForwardModel.images``), as a constant reference-arm OPD ``delta * lambda / (2 pi)``
(field times ``exp(+i delta)``; tests/optics/propagation/test_forward.py checks those steps against
the crossed OTF term and a reference OPD given to ``two_arm_pupil``).  The OTF lobe at -B is
``main(x + s) conj(ref(s))``, so it must turn by ``exp(-i delta)``;
``test_reference_step_turns_the_minus_b_lobe_by_minus_delta`` pins that on the plain retriever
and ``test_opposite_step_sign_extracts_nothing`` on this one.
Truth: the Zernike WFE evaluated at the map coordinates, compared inside R - 2r (the rim is
blurred by the reference disk, eq. 15).
"""

import warnings

import numpy as np
import pytest

from tiwfs.optics.io.fits_io import read_frame_cube, write_frame_cube
from tiwfs.optics.io.frame import Frame
from tiwfs.optics.propagation.forward import ForwardModel
from tiwfs.optics.propagation.two_arm import two_arm_pupil
from tiwfs.optics.pupil.sampling import Geometry, Sampling
from tiwfs.optics.pupil.zernike import synthesize
from tiwfs.optics.retrieval.phase_shift import design_matrix, phase_shift_weights
from tiwfs.optics.retrieval.retriever import Retriever

N = 256
LAM = 1.0e-6
FOCAL = 20.0
PIX = 0.01  # OTF pixel in pupil coordinates (m)
SAMPLING = Sampling.from_pupil_pixel(N, LAM, FOCAL, PIX)
R = 20 * PIX
r = 2 * PIX
WIDE = Geometry(R, r, 70 * PIX)  # B > 3R + r = 62 px: plain retrieval valid
NARROW = Geometry(R, r, 35 * PIX)  # R + r = 22 px < B < 3R + r: only phase shifting
COEFFICIENTS = {4: 0.06 * LAM, 6: -0.04 * LAM, 7: 0.03 * LAM, 11: 0.02 * LAM}
TOL = LAM / 200
FOUR = (0.0, np.pi / 2, np.pi, 3 * np.pi / 2)


def main_opd(x, y):
    return synthesize(COEFFICIENTS, x, y, R)


def simulate(geometry, steps, errors=None, gains=None, axis=None):
    """(K, n, n) PSFs with reference steps ``steps + errors``, frame k scaled by ``gains[k]``."""
    errors = np.zeros(len(steps)) if errors is None else np.asarray(errors)
    gains = np.ones(len(steps)) if gains is None else np.asarray(gains)
    pupil = two_arm_pupil(N, PIX, geometry, main_opd=main_opd)
    images = ForwardModel(SAMPLING, optical_axis=axis).images(pupil, np.asarray(steps) + errors)
    # float32, as the forward model and FITS give it.
    scaled = [(gain * image).astype(np.float32) for gain, image in zip(gains, images, strict=True)]
    return np.stack(scaled)


def error_rms(result):
    """RMS (m) of retrieved minus true WFE inside R - 2r, piston removed."""
    x, y = result.x[None, :], result.y[:, None]
    inner = result.mask & (x**2 + y**2 <= (R - 2 * r) ** 2)
    difference = result.wfe[inner] - synthesize(COEFFICIENTS, x, y, R)[inner]
    return float(np.std(difference))


def shifter(geometry, steps, sampling=SAMPLING, **settings):
    """The phase-shift retriever of the reference steps ``steps`` (radians)."""
    return Retriever(geometry, sampling, "phase-shift", steps=steps, **settings)


def plain(geometry, frame):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", UserWarning)
        return Retriever(geometry, SAMPLING, allow_overlap=True).retrieve(frame)


@pytest.fixture(scope="module")
def narrow_four():
    return simulate(NARROW, FOUR)


# --- weights and sign ----------------------------------------------------------------------


def test_uniform_steps_give_the_closed_form_weights():
    # For K uniform steps the design matrix has orthogonal columns: w_k = exp(+i delta_k) / K.
    for count in (3, 4, 5):
        steps = 2 * np.pi * np.arange(count) / count
        np.testing.assert_allclose(
            phase_shift_weights(steps), np.exp(1j * steps) / count, atol=1e-12
        )


def test_weights_cancel_the_central_and_mirror_terms():
    steps = np.array([0.0, 1.1, 2.9, 4.4])
    w = phase_shift_weights(steps)
    np.testing.assert_allclose(
        [w.sum(), (w * np.exp(-1j * steps)).sum(), (w * np.exp(1j * steps)).sum()],
        [0, 1, 0],
        atol=1e-12,
    )
    np.testing.assert_allclose(design_matrix(steps)[:, 1], np.exp(-1j * steps))


def test_reference_step_turns_the_minus_b_lobe_by_minus_delta():
    delta = 0.7
    frames = simulate(WIDE, (0.0, delta))
    retriever = Retriever(WIDE, SAMPLING)
    ratio = retriever.lobe(frames[1])[retriever.mask] / retriever.lobe(frames[0])[retriever.mask]
    np.testing.assert_allclose(np.angle(ratio), -delta, atol=1e-4)
    np.testing.assert_allclose(np.abs(ratio), 1, atol=1e-4)


def test_opposite_step_sign_extracts_nothing():
    frames = simulate(WIDE, FOUR[:3])
    right = shifter(WIDE, FOUR[:3]).lobe(frames)
    # Negated steps select the +B mirror term, which is zero on the -B window.
    wrong = shifter(WIDE, [-s for s in FOUR[:3]]).lobe(frames)
    assert np.abs(wrong).max() < 1e-4 * np.abs(right).max()


# --- (a) wide baseline: same as the plain method -----------------------------------------


def test_wide_baseline_matches_the_plain_retriever_and_truth():
    frames = simulate(WIDE, FOUR)
    retriever = shifter(WIDE, FOUR)
    result = retriever.retrieve(frames)
    reference = Retriever(WIDE, SAMPLING).retrieve(frames[0])
    assert result.method == "phase-shift"
    np.testing.assert_array_equal(result.mask, reference.mask)
    np.testing.assert_array_equal(result.x, reference.x)
    np.testing.assert_array_equal(result.y, reference.y)
    # Same lobe, on the same OTF normalisation (1 at the origin).
    np.testing.assert_allclose(
        result.field, reference.field, rtol=0, atol=1e-5 * np.abs(reference.field).max()
    )
    np.testing.assert_allclose(
        result.wfe[result.mask], reference.wfe[reference.mask], rtol=0, atol=1e-5 * LAM
    )
    assert error_rms(result) < TOL
    assert error_rms(reference) < TOL


# --- (b), (c) short baseline ---------------------------------------------------------------


def test_short_baseline_is_refused_by_the_plain_geometry_check():
    with pytest.raises(ValueError, match="3R \\+ r"):
        NARROW.validate(PIX, N)


@pytest.mark.parametrize("count", [3, 4, 5])
def test_short_baseline_retrieves_with_uniform_steps(count):
    steps = 2 * np.pi * np.arange(count) / count
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # phase shifting accepts the overlap silently
        retriever = shifter(NARROW, steps)
    frames = simulate(NARROW, steps)
    ps_error = error_rms(retriever.retrieve(frames))
    plain_error = error_rms(plain(NARROW, frames[0]))
    assert ps_error < TOL
    # The central term biases the plain lobe: measured 0.038 waves against 0.0015.
    assert plain_error > 5 * ps_error
    assert plain_error > TOL


def test_non_uniform_known_steps():
    steps = (0.0, 1.1, 2.9, 4.4)
    result = shifter(NARROW, steps).retrieve(simulate(NARROW, steps))
    assert error_rms(result) < TOL


def test_baseline_along_y_and_shifted_optical_axis():
    # theta = 90 deg puts the lobe's x lags on both sides of 0 (wrapped indices), and an
    # off-centre optical axis exercises the shared ramp.
    geometry = Geometry(R, r, 35 * PIX, baseline_angle=np.pi / 2)
    axis = (125.0, 131.0)
    frames = simulate(geometry, FOUR, axis=axis)
    result = shifter(geometry, FOUR, optical_axis=axis).retrieve(frames)
    assert error_rms(result) < TOL


def test_cube_list_and_frames_are_equivalent(narrow_four):
    retriever = shifter(NARROW, FOUR)
    frames = [Frame(plane, LAM, FOCAL, SAMPLING.pixel_pitch, NARROW) for plane in narrow_four]
    cube = retriever.retrieve(narrow_four).wfe
    np.testing.assert_array_equal(retriever.retrieve(list(narrow_four)).wfe, cube)
    np.testing.assert_array_equal(retriever.retrieve(frames).wfe, cube)


# --- (d), (e) refusals ---------------------------------------------------------------------


@pytest.mark.parametrize(
    ("steps", "match"),
    [
        ((0.3, 0.3, 0.3, 0.3), "rank 1 < 3"),
        ((0.0, np.pi), "at least 3"),
        ((0.0, 2 * np.pi, np.pi), "rank 2 < 3"),
        ((0.0, 0.01, 0.02), "condition number .* > max_condition = 100"),
        ((0.0, np.nan, 1.0), "steps\\[1\\] = nan is not finite"),
        (np.zeros((2, 2)), "1-D"),
    ],
)
def test_degenerate_steps_raise(steps, match):
    with pytest.raises(ValueError, match=match):
        phase_shift_weights(steps)
    with pytest.raises(ValueError, match=match):
        shifter(NARROW, steps)


def test_condition_limit_is_a_parameter():
    steps = (0.0, 0.5, 1.0)  # condition number 33
    with pytest.raises(ValueError, match="33 > max_condition = 10"):
        phase_shift_weights(steps, max_condition=10)
    assert phase_shift_weights(steps, max_condition=50).shape == (3,)


@pytest.mark.parametrize("baseline", [22 * PIX, 15 * PIX])
def test_baseline_not_beyond_r_plus_r_raises(baseline):
    with pytest.raises(ValueError, match="<= R \\+ r = 0.22 m"):
        shifter(Geometry(R, r, baseline), FOUR)


def test_aliasing_is_still_checked():
    with pytest.raises(ValueError, match="alias"):
        shifter(Geometry(R, r, 110 * PIX), FOUR)


def test_bad_frames_raise(narrow_four):
    retriever = shifter(NARROW, FOUR)
    with pytest.raises(ValueError, match="expected \\(4, 256, 256\\)"):
        retriever.retrieve(narrow_four[:3])
    dark = narrow_four.copy()
    dark[2] = 0
    with pytest.raises(ValueError, match="frames\\[2\\] holds no light"):
        retriever.retrieve(dark)
    broken = narrow_four.copy()
    broken[1, 5, 7] = np.nan
    with pytest.raises(ValueError, match="frames\\[1\\] contains 1 non-finite .* \\[y=5, x=7\\]"):
        retriever.retrieve(broken)


# --- (f) tolerance -------------------------------------------------------------------------


@pytest.fixture(scope="module")
def ideal_error(narrow_four):
    return error_rms(shifter(NARROW, FOUR).retrieve(narrow_four))


def test_step_error_only_scales_the_lobe(narrow_four, ideal_error):
    # T0 does not depend on the step and X~ lies outside the -B window, so a piston step error
    # multiplies X by the constant sum_k w_k exp(-i delta'_k): a piston, removed.
    error = 0.05
    frames = simulate(NARROW, FOUR, errors=(0, error, 0, 0))
    retriever = shifter(NARROW, FOUR)
    ideal = retriever.lobe(narrow_four)
    shifted = retriever.lobe(frames)
    true_steps = np.array(FOUR) + [0, error, 0, 0]
    gain = (retriever.source.weights * np.exp(-1j * true_steps)).sum()  # 1 + (exp(-i e) - 1) / 4
    mask = retriever.mask
    np.testing.assert_allclose(
        shifted[mask], gain * ideal[mask], rtol=0, atol=1e-5 * np.abs(ideal).max()
    )
    assert abs(error_rms(retriever.retrieve(frames)) - ideal_error) < 1e-6 * LAM


def test_normalised_flux_makes_an_intensity_change_harmless(narrow_four, ideal_error):
    brighter = narrow_four * np.array([1, 1.05, 1, 1])[:, None, None]
    normalised = shifter(NARROW, FOUR).retrieve(brighter)
    assert abs(error_rms(normalised) - ideal_error) < 1e-6 * LAM
    raw = shifter(NARROW, FOUR, normalise_flux=False).retrieve(brighter)
    # Without it T0 leaks with weight 0.05 w_1 where it overlaps the lobe: measured 0.019 waves,
    # bounded but far above the 0.0015-wave floor.
    assert 5 * ideal_error < error_rms(raw) < 0.05 * LAM


def test_intensity_change_is_harmless_when_the_lobes_are_isolated():
    # With B > 3R + r the leaking T0 is zero on the lobe window, normalised or not.
    frames = simulate(WIDE, FOUR, gains=(1, 1.05, 1, 1))
    ideal = error_rms(shifter(WIDE, FOUR).retrieve(simulate(WIDE, FOUR)))
    raw = shifter(WIDE, FOUR, normalise_flux=False).retrieve(frames)
    assert abs(error_rms(raw) - ideal) < 1e-6 * LAM


def test_apodization_halves_the_error_of_a_detector_that_truncates_the_psf():
    # Frames that are the central quarter of frames twice as wide (same pitch, pupil sampled
    # 2x finer): the detector loses the PSF wings instead of wrapping them.  Their retrieval
    # is compared with the whole frames' on the common points, so the r-blur that both share
    # cancels and only the truncation's error is left.
    wide = Sampling.from_pupil_pixel(2 * N, LAM, FOCAL, PIX / 2)
    pupil = two_arm_pupil(2 * N, PIX / 2, NARROW, main_opd=main_opd)
    whole = ForwardModel(wide).images(pupil, FOUR)
    cropped = [frame[N // 2 : N + N // 2, N // 2 : N + N // 2] for frame in whole]
    assert 0.98 < cropped[0].sum() / whole[0].sum() < 0.995  # the wings really are cut
    reference = shifter(NARROW, FOUR, sampling=wide).retrieve(np.stack(whole))

    def truncation_error(apodization):
        retriever = shifter(NARROW, FOUR, apodization=apodization)
        result = retriever.retrieve(np.stack(cropped))
        # The cropped frame's map pixels are every other pixel of the whole frame's map.
        rows = np.searchsorted(np.round(reference.y / PIX, 6), np.round(result.y / PIX, 6))
        cols = np.searchsorted(np.round(reference.x / PIX, 6), np.round(result.x / PIX, 6))
        np.testing.assert_allclose(reference.x[cols], result.x, atol=1e-12)
        np.testing.assert_allclose(reference.y[rows], result.y, atol=1e-12)
        difference = result.wfe - reference.wfe[np.ix_(rows, cols)]
        x, y = result.x[None, :], result.y[:, None]
        inner = result.mask & (x**2 + y**2 <= (R - 2 * r) ** 2)
        return float(np.std(difference[inner]))

    bare, tapered = truncation_error(0.0), truncation_error(0.5)
    # Measured: lambda/8900 bare, lambda/16700 tapered (the combination removes the central
    # term, so its truncation ringing is gone; what is left is the lobe's own ringing).
    assert tapered < 0.7 * bare
    assert bare < LAM / 2000  # small beside the r-blur floor (~lambda/600 here)


# --- (g) FITS cube -------------------------------------------------------------------------


def test_frame_cube_round_trip(tmp_path, narrow_four):
    steps = (0.0, 1.1, 2.9, 4.4)
    data = simulate(NARROW, steps)
    crpix = (N / 2 + 1, N / 2 + 1)
    frames = [Frame(plane, LAM, FOCAL, SAMPLING.pixel_pitch, NARROW, crpix) for plane in data]
    path = tmp_path / "cube.fits"
    write_frame_cube(path, frames, steps)
    read, read_steps = read_frame_cube(path)
    retriever = Retriever.for_frames(read, read_steps)
    np.testing.assert_array_equal(retriever.source.steps, steps)
    assert retriever.geometry == NARROW
    assert retriever.optical_axis == (N // 2, N // 2)
    result = retriever.retrieve(read)
    direct = shifter(NARROW, steps).retrieve(data)
    np.testing.assert_array_equal(result.wfe, direct.wfe)
    assert error_rms(result) < TOL


def test_for_frames_checks_the_set(narrow_four):
    frames = [Frame(p, LAM, FOCAL, SAMPLING.pixel_pitch, NARROW) for p in narrow_four]
    with pytest.raises(ValueError, match="steps has 3 values for 4 frames"):
        Retriever.for_frames(frames, FOUR[:3])
    other = Frame(narrow_four[3], LAM, FOCAL, SAMPLING.pixel_pitch, WIDE)
    with pytest.raises(ValueError, match="frames\\[3\\].geometry"):
        Retriever.for_frames([*frames[:3], other], FOUR)
    with pytest.raises(ValueError, match="frames is empty"):
        Retriever.for_frames([], [])
