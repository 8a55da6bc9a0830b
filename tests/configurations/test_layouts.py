"""The three layouts: nominal image quality, perturbation physics, C_A, OPD between arms."""

import math

import numpy as np
import pytest
from layout_designs import HENE, PAPER, fizeau, intermediate, michelson

from tiwfs.configurations.fizeau import main_arm
from tiwfs.configurations.telescope import Telescope
from tiwfs.optics.propagation.imaging import psf
from tiwfs.optics.pupil import zernike
from tiwfs.optics.pupil.sampling import Sampling
from tiwfs.optics.pupil.support import PupilSupport
from tiwfs.optics.raytrace.wavefront import opd, pupil_map
from tiwfs.optics.retrieval.retriever import Retriever

LAYOUTS = {"fizeau": fizeau, "intermediate": intermediate, "michelson": michelson}


def arm_rms_waves(layout, arm):
    return layout.summary()[arm]["rms_wfe"] / HENE


@pytest.mark.parametrize("kind", sorted(LAYOUTS))
def test_nominal_arms_are_better_than_lambda_over_50(kind):
    layout = LAYOUTS[kind]()
    assert arm_rms_waves(layout, "main") < 1 / 50
    assert arm_rms_waves(layout, "reference") < 1 / 50
    # The nominal design is balanced: no OPD between arms at zero settings.
    assert abs(layout.arms.opd_between_arms) < 1e-12


def retrieved(layout, n, pixel):
    """Plain retrieval (no unwrapping) of a layout's simulated frame on its main support."""
    arms = layout.arms
    sampling = Sampling.from_pupil_pixel(n, HENE, 5.0, pixel)
    frame = psf(arms.pupil(n, pixel), sampling)
    retriever = Retriever(arms.geometry, sampling, unwrap="none", support=arms.main_support)
    return retriever.retrieve(frame)


def test_retrieval_of_a_nominal_fizeau_frame_is_flat():
    retrieval = retrieved(fizeau(), 1024, 0.5 / 129)
    values = retrieval.wfe[retrieval.mask]
    # Better than the paper's best plain-method accuracy (Table 1: lambda/88 RMS).
    assert np.std(values) / HENE < 1 / 88


def fitted_main_terms(layout, js=(2, 3, 7, 8)):
    arms = layout.arms
    n, radius = 64, arms.geometry.pupil_radius
    coordinates = (np.arange(n) - n // 2) * (2 * radius / (n - 2))
    x, y = np.meshgrid(coordinates, coordinates)
    values, valid = arms.main_map(x, y)
    mask = valid & (x**2 + y**2 <= radius**2)
    return dict(zip(js, zernike.fit(values, mask, x, y, radius, list(js)), strict=True))


def test_m2_decenter_coma_matches_the_engines_own_trace_and_is_linear():
    nominal = fizeau()
    small = nominal.perturbed(m2_decenter_y=50e-6)
    double = nominal.perturbed(m2_decenter_y=100e-6)
    coma = fitted_main_terms(small)[7]
    assert coma != 0
    assert fitted_main_terms(double)[7] == pytest.approx(2 * coma, rel=2e-3)
    # The same prescription traced directly: M2 is surface 1 of the main arm.
    direct = nominal.arms.main.replace_surface(1, decenter=(0.0, 50e-6, 0.0))
    mask_map = pupil_map(direct, 64, wavelength=HENE)
    assert mask_map.zernike((2, 3, 7, 8))[7] == pytest.approx(coma, rel=1e-9)
    # Perturbing made a new layout; the nominal one is untouched.
    assert nominal.perturbation == {} and fitted_main_terms(nominal)[7] == pytest.approx(
        0, abs=1e-13
    )


def _reference_change(dofs, monolithic):
    """Tilt-free change of the Fizeau reference map, and of the parent telescope's OPD at the
    same off-axis pupil points (against the same reference sphere), for a perturbation."""
    n, r = 48, PAPER["reference_radius"]
    coordinates = (np.arange(n) - n // 2) * (2 * r / (n - 2))
    xi, eta = np.meshgrid(coordinates, coordinates)
    inside = xi**2 + eta**2 <= r**2
    nominal = fizeau(monolithic=monolithic)
    maps = []
    for layout in (nominal, nominal.perturbed(**dofs)):
        arms = layout.arms
        # The main arm is the whole parent telescope; traced at the baseline, unvignetted.
        parent, _ = opd(
            main_arm(layout.telescope, layout, HENE),
            xi + layout.baseline,
            eta,
            wavelength=HENE,
            sphere=arms.reference_sphere,
        )
        maps.append((arms.reference_map(xi, eta)[0], parent))

    def tilt_free(change):
        tilt = zernike.fit(change, inside, xi, eta, r, [1, 2, 3])
        return (change - zernike.synthesize(dict(zip((1, 2, 3), tilt, strict=True)), xi, eta, r))[
            inside
        ]

    return [tilt_free(after - before) for before, after in zip(*maps, strict=True)]


@pytest.mark.parametrize(
    "dofs",
    [
        {"m2_despace": 20e-6},
        {"m2_decenter_x": 30e-6},
        {"m2_tilt_y": 1e-4},
        {"m2_radius_error": 1e-3},
        {"m1_conic_error": 1e-4},
    ],
)
def test_monolithic_fizeau_sections_follow_their_parent_mirrors(dofs):
    # M1' and M2' are parts of M1 and M2: a main-mirror error changes the reference arm as
    # it changes the bare telescope traced at the baseline (measured to 1e-4 relative; the
    # delay line's pointing tilt is the only difference).
    reference, parent = _reference_change(dofs, monolithic=True)
    assert np.std(reference) > 5e-10
    assert np.std(reference - parent) < 1e-3 * np.std(reference)
    # As separate mirrors, the sections ignore it (only P, the sphere centre, may move).
    separate, _ = _reference_change(dofs, monolithic=False)
    assert np.std(separate) < 0.05 * np.std(reference)


def test_a_section_error_adds_to_its_parents_error():
    x = np.linspace(-0.02, 0.02, 9)
    monolithic = fizeau().perturbed(m2_decenter_x=20e-6, ref_m2_decenter_x=5e-6)
    separate = fizeau(monolithic=False).perturbed(m2_decenter_x=20e-6, ref_m2_decenter_x=25e-6)
    np.testing.assert_array_equal(
        monolithic.arms.reference_map(x, 0 * x)[0], separate.arms.reference_map(x, 0 * x)[0]
    )
    np.testing.assert_array_equal(
        monolithic.arms.main_map(x, 0 * x)[0], separate.arms.main_map(x, 0 * x)[0]
    )


def test_m2_tilt_gives_linear_coma():
    one = fitted_main_terms(fizeau().perturbed(m2_tilt_x=1e-4))[7]
    two = fitted_main_terms(fizeau().perturbed(m2_tilt_x=2e-4))[7]
    assert two == pytest.approx(2 * one, rel=2e-3) and one != 0


@pytest.mark.parametrize("kind", ["fizeau", "intermediate"])
def test_delay_line_error_shifts_the_opd_between_arms_one_for_one(kind):
    layout = LAYOUTS[kind]()
    for error in (1e-6, -3.5e-6):
        shifted = layout.perturbed(delay_error=error).arms.opd_between_arms
        assert shifted == pytest.approx(error, rel=1e-9, abs=1e-15)


def test_michelson_stretcher_error_shifts_the_opd_one_for_one():
    assert michelson().perturbed(stretch_error=2e-6).arms.opd_between_arms == pytest.approx(2e-6)


def reference_slope(layout):
    """Least-squares (x, y) slope of the reference map, metres per metre."""
    arms = layout.arms
    r = arms.geometry.reference_radius
    xi, eta = np.meshgrid(np.linspace(-r, r, 31), np.linspace(-r, r, 31))
    inside = xi**2 + eta**2 <= r**2
    values, valid = arms.reference_map(xi[inside], eta[inside])
    design = np.stack([np.ones(valid.sum()), xi[inside][valid], eta[inside][valid]], axis=1)
    return np.linalg.lstsq(design, values[valid], rcond=None)[0][1:]


@pytest.mark.parametrize("kind", ["fizeau", "intermediate"])
def test_fold_tilt_tilts_the_reference_wavefront_by_twice_the_angle(kind):
    layout = LAYOUTS[kind]()
    base = reference_slope(layout)
    angle = 20e-6
    tilted = reference_slope(layout.perturbed(fold_tilt_x=angle))
    change = tilted - base
    # A tilt about x turns the collimated beam in the y-z plane by twice the angle.
    assert math.hypot(*change) == pytest.approx(2 * angle, rel=1e-3)
    assert abs(change[0]) < 1e-3 * abs(change[1])


def test_amplitude_ratio_counts_the_extra_reflections():
    layout = fizeau(reflectivity=0.9)
    assert layout.arms.amplitude_ratio == pytest.approx(0.9**2)  # 4 more mirrors, amplitude
    assert intermediate(reflectivity=0.9, lens_transmission=0.99).arms.amplitude_ratio == (
        pytest.approx(0.9**2 * 0.99**2)
    )


def test_michelson_coupling_and_amplitude_ratio_above_one_with_a_large_auxiliary():
    from dataclasses import replace

    from tiwfs.configurations.fiber import AuxiliaryTelescope

    layout = michelson()
    clear = replace(layout.auxiliary, obscuration=0.0)
    clear = replace(clear, focal_length=clear.best_focal_length(layout.fiber, HENE))
    tuned = replace(layout, auxiliary=clear)
    assert tuned.coupling == pytest.approx(0.8145, rel=0.01)
    small = replace(
        tuned, auxiliary=replace(clear, diameter=0.05, focal_length=clear.focal_length / 4)
    )
    large = replace(tuned, auxiliary=AuxiliaryTelescope(0.4, clear.focal_length * 2))
    assert small.amplitude_ratio < 1 < large.amplitude_ratio
    # C_A^2 grows as the collecting area at fixed coupling.
    assert large.amplitude_ratio**2 / small.amplitude_ratio**2 == pytest.approx(
        large.auxiliary.area / small.auxiliary.area * large.coupling / small.coupling, rel=1e-9
    )


def test_michelson_reference_profile_is_the_truncated_gaussian_with_unit_rms():
    layout = michelson()
    r = layout.reference_radius
    x, y = np.meshgrid(np.linspace(-r, r, 401), np.linspace(-r, r, 401))
    inside = x**2 + y**2 <= r**2
    profile = layout.reference_profile(x, y)
    assert np.sqrt(np.mean(profile[inside] ** 2)) == pytest.approx(1.0, rel=2e-3)
    w = layout.beam_ratio * r
    assert profile[200, 200] / profile[200, 400] == pytest.approx(math.exp(r**2 / w**2), rel=1e-9)


def test_intermediate_opd_against_wavelength_follows_the_glass_dispersion():
    layout = intermediate()
    from tiwfs.optics.raytrace.materials import glass

    bk7 = glass("N-BK7")
    thickness = layout.telephoto.front_thickness + layout.telephoto.rear_thickness
    for wavelength in (486.1e-9, 656.3e-9):
        shift = layout.at_wavelength(wavelength).arms.opd_between_arms
        expected = thickness * float(bk7.index(wavelength) - bk7.index(HENE))
        assert shift == pytest.approx(expected, rel=0.05)


def test_unknown_degree_of_freedom_is_named():
    with pytest.raises(ValueError, match=r"unknown degree\(s\) of freedom \['m3_tilt'\]"):
        fizeau().perturbed(m3_tilt=1.0)
    with pytest.raises(ValueError, match="baseline 0.7 m must exceed 3R \\+ r = 0.775"):
        fizeau(baseline=0.7)


def test_zeroing_setting_cancels_a_delay_error():
    layout = fizeau().perturbed(delay_error=3.3e-6)
    zeroing = layout.zeroing_setting()
    assert zeroing["setting"] == pytest.approx(-3.3e-6, abs=1e-9)
    assert zeroing["in_range"] and abs(zeroing["residual"]) <= layout.delay_line.step
    fixed = layout.with_settings(delay_setting=zeroing["setting"])
    assert abs(fixed.arms.opd_between_arms) <= layout.delay_line.step


def test_refocus_moves_the_common_detector_for_both_arms():
    for kind in ("fizeau", "intermediate", "michelson"):
        layout = LAYOUTS[kind]().perturbed(focus=1e-3)
        frames = layout.arms.main.frames[-1], layout.arms.reference.frames[-1]
        np.testing.assert_allclose(frames[0].origin, frames[1].origin, atol=1e-12)
        assert frames[0].origin[2] == pytest.approx(0.25 + 1e-3)
        # The reference beam arrives at sin(theta) = B / F: 1 mm past focus its chief ray has
        # walked 1 mm x tan(theta) across the detector (the main one arrives on axis).
        theta = np.arcsin(1.0 / 5.0)
        miss = layout.arms.reference_miss()
        assert abs(miss[0]) == pytest.approx(1e-3 * np.tan(theta), rel=2e-3)
        assert abs(miss[1]) < 1e-8


def test_the_delay_actuator_stops_at_the_end_of_its_stroke():
    layout = fizeau().perturbed(delay_error=80e-6)  # beyond the +-50 um of the line
    zeroing = layout.zeroing_setting()
    assert not zeroing["in_range"]
    assert zeroing["setting"] == pytest.approx(-50e-6)
    assert zeroing["residual"] == pytest.approx(30e-6, rel=1e-6)


SEGMENTED = Telescope.design(
    0.5, 5.0, 1.25, 0.25, support=PupilSupport(segment_rings=1, segment_gap=0.004)
)


def test_segment_pistons_move_only_their_segment_of_the_main_arm():
    nominal = fizeau(telescope=SEGMENTED)
    segments = SEGMENTED.pupil_support()
    names = sorted(nominal.degrees_of_freedom)
    assert [n for n in names if n.startswith("segment_piston_")] == [
        f"segment_piston_{k}" for k in range(len(segments.centres))
    ]
    moved = nominal.perturbed(segment_piston_3=40e-9)
    x, y = segments.centres[:, 0] * 0.8, segments.centres[:, 1] * 0.8  # inside each segment
    before, _ = nominal.arms.main_map(x, y)
    after, valid = moved.arms.main_map(x, y)
    assert valid.all()
    np.testing.assert_allclose(after - before, np.where(np.arange(7) == 3, 40e-9, 0.0), atol=1e-15)
    xi = np.linspace(-0.02, 0.02, 5)
    np.testing.assert_array_equal(
        moved.arms.reference_map(xi, 0 * xi)[0], nominal.arms.reference_map(xi, 0 * xi)[0]
    )


def test_a_retrieved_segment_piston_matches_the_applied_one():
    layout = fizeau(telescope=SEGMENTED).perturbed(segment_piston_5=60e-9)
    result = retrieved(layout, 512, 0.5 / 64)
    labels = layout.arms.main_support.labels(*np.meshgrid(result.x, result.y))
    inside = result.mask & (labels >= 0)
    medians = [np.median(result.wfe[inside & (labels == k)]) for k in range(7)]
    others = np.median([m for k, m in enumerate(medians) if k != 5])
    # The plain method blurs the segment edges; the segment's median sees the piston
    # (measured: 59.95 nm).
    assert medians[5] - others == pytest.approx(60e-9, rel=0.05)


def test_segment_pistons_need_a_segmented_primary():
    with pytest.raises(ValueError, match="segment_piston_0"):
        fizeau().perturbed(segment_piston_0=1e-8)
    with pytest.raises(ValueError, match="segment_piston_7"):
        fizeau(telescope=SEGMENTED).perturbed(segment_piston_7=1e-8)
