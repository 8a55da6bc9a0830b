"""``tiwfs simulate``: a detector frame (or a phase-stepped cube) as FITS.

Parse the options, build the forward model's inputs (a two-arm pupil from the geometry and
Zernike options, or a traced design's pupil per phase step), let
:class:`~tiwfs.optics.propagation.forward.ForwardModel` make the frames, write them.
"""

from __future__ import annotations

import argparse
import math
import warnings
from dataclasses import replace

from tiwfs.analysis.cli.file_kinds import check_kind
from tiwfs.analysis.cli.options import (
    add_check,
    bounded_length,
    count,
    geometry_options,
    limits,
    number,
    ordered,
    output_file,
    parse_zernike,
    refuse_overwriting_input,
    support_from_options,
    support_options,
    zernike_term,
)

#: The largest ``--n``: a 8192 x 8192 complex frame is 1 GiB, and a run holds several.
MAX_N = 8192
#: The largest ``--phase-steps`` value, radians: the value of
#: :data:`tiwfs.optics.io.fits_header.MAX_PHASE_STEP` (tests check), a thousand waves of delay,
#: written out so that the parser loads no numpy; a larger one would write a cube that
#: tiwfs retrieve refuses.
MAX_PHASE_STEP = 2000 * math.pi
#: The fewest pupil samples across 2R: the value of
#: :data:`tiwfs.optics.retrieval.retriever.MIN_PUPIL_SAMPLES` (tests check), written out so that the
#: parser loads no numpy; fewer would write a frame that tiwfs retrieve refuses.
MIN_PUPIL_SAMPLES = 3


def register(commands) -> None:
    """Add the command's parser to ``commands`` (an argparse sub-parsers action)."""
    simulate = commands.add_parser("simulate", help="simulate a detector frame (FITS)")
    simulate.add_argument(
        "design",
        nargs="?",
        help="layout design TOML: its traced arms and geometry replace the geometry options "
        "(wavelength, focal length, diameters, baseline, support); --zernike, "
        "--reference-zernike and --wfe add to its traced arms",
    )
    simulate.add_argument("--out", type=output_file, required=True, help="FRAME.fits to write")
    simulate.add_argument("--n", type=count(2, MAX_N), default=1024, help="array size (even)")
    simulate.add_argument(
        "--pupil-samples",
        type=number(MIN_PUPIL_SAMPLES),
        default=129,
        help="pupil pixels across 2R (>= 3, the fewest a retrieval accepts)",
    )
    geometry_options(simulate, required=True)
    simulate.add_argument(
        "--amplitude-ratio",
        type=number(0.0, low_included=False),
        default=1.0,
        help="C_A = A_r / A_R",
    )
    for option, text in (
        ("--zernike", "main-arm Noll Zernike terms (unit-RMS), e.g. 4=0.1 6=0.05"),
        ("--reference-zernike", "reference-arm Zernike terms over the reference disk"),
    ):
        simulate.add_argument(
            option, type=zernike_term, nargs="*", default=[], metavar="J=VALUE", help=text
        )
    simulate.add_argument(
        "--zernike-unit",
        default="waves",
        choices=("waves", "nm", "m"),
        help="unit of the --zernike and --reference-zernike coefficients",
    )
    simulate.add_argument("--wfe", help="WFE FITS map (BUNIT, PUPSCALE) added to the main arm")
    support_options(simulate)
    simulate.add_argument("--oversample", type=count(1, 64), default=1, help="grey-edge sub-pixels")
    simulate.add_argument(
        "--bandwidth",
        type=bounded_length("--bandwidth"),
        default=0.0,
        help="full spectral width: m, or with a unit ('10 nm'); 0: monochromatic",
    )
    simulate.add_argument(
        "--spectral-samples",
        type=count(1, 1001),
        default=11,
        help="wavelengths summed across --bandwidth (equal weights)",
    )
    source = simulate.add_argument_group("source and detector (default: a noiseless frame)")
    source.add_argument(
        "--photons",
        type=number(0.0, low_included=False),
        help="photons reaching the detector per frame",
    )
    source.add_argument(
        "--magnitude", type=number(-30.0, 40.0), help="star magnitude (instead of --photons)"
    )
    source.add_argument("--band", default="V", help="photometric band of --magnitude")
    source.add_argument("--exposure", type=number(0.0, low_included=False), default=0.01, help="s")
    source.add_argument(
        "--throughput",
        type=number(0.0, 1.0, low_included=False),
        default=1.0,
        help="optics transmission",
    )
    source.add_argument(
        "--filter-width",
        type=number(0.0, 1.0, low_included=False),
        help="narrow filter dlambda/lambda inside --band (default: the whole band)",
    )
    source.add_argument(
        "--qe", type=number(0.0, 1.0, low_included=False), default=0.9, help="quantum efficiency"
    )
    source.add_argument("--read-noise", type=number(0.0), default=3.0, help="e- RMS")
    source.add_argument("--dark-current", type=number(0.0), default=0.0, help="e-/s")
    source.add_argument("--full-well", type=number(0.0, low_included=False), default=1e5, help="e-")
    source.add_argument("--gain", type=number(0.0, low_included=False), default=1.0, help="e-/ADU")
    source.add_argument(
        "--adc-bits",
        type=count(1, 24),
        default=16,
        help="digitiser resolution (saturates at 2^bits - 1)",
    )
    source.add_argument("--bias", type=number(0.0), default=100.0, help="ADU")
    source.add_argument("--no-pixel-mtf", action="store_true", help="skip pixel integration")
    source.add_argument(
        "--seed", type=count(0, 2**63 - 1), default=0, help="noise seed (same seed, same frame)"
    )
    simulate.add_argument(
        "--phase-steps",
        type=number(-MAX_PHASE_STEP, MAX_PHASE_STEP),
        nargs="*",
        default=[],
        metavar="RAD",
        help="delay-line steps on the reference arm (>= 3): writes a FITS cube with PHSTEPk",
    )
    # A band wider than the wavelength is no longer quasi-monochromatic light.  With a design
    # the wavelength is the design's, checked once it is read (_design_inputs).
    wider = ordered("--bandwidth", "--wavelength")
    add_check(
        simulate, lambda args: _design_replaced(simulate, args) if args.design else wider(args)
    )
    simulate.set_defaults(run=run)


#: The options a design replaces (its geometry, amplitude ratio and support), refused with one.
DESIGN_REPLACES = (
    "--wavelength", "--focal-length", "--pupil-diameter", "--reference-diameter", "--baseline",
    "--baseline-angle", "--crpix", "--amplitude-ratio", "--obscuration", "--spiders",
    "--spider-width", "--segments", "--segment-gap",
)  # fmt: skip


def _design_replaced(parser: argparse.ArgumentParser, args: argparse.Namespace) -> str:
    """A usage error naming the options given beside a design that its own values replace."""
    given = [
        option
        for option in DESIGN_REPLACES
        if getattr(args, _dest(option)) != parser.get_default(_dest(option))
    ]
    if not given:
        return ""
    return (
        f"{', '.join(given)}: {args.design} sets these itself (its geometry, arms and support); "
        "leave them out, or edit the design"
    )


def _dest(option: str) -> str:
    return option.lstrip("-").replace("-", "_")


def run(args: argparse.Namespace) -> int:
    import numpy as np

    from tiwfs.optics.io.fits_io import write_frame, write_frame_cube
    from tiwfs.optics.propagation.forward import ForwardModel
    from tiwfs.optics.propagation.spectrum import Spectrum

    refuse_overwriting_input(args.out, design=args.design, wfe=args.wfe)
    build = _design_inputs if args.design else _option_inputs
    pupil, sampling, geometry, support, axis, amplitude_ratio = build(args)
    detector, photons = _detector(args, geometry, amplitude_ratio)
    model = ForwardModel(
        sampling,
        Spectrum.top_hat(sampling.wavelength, args.bandwidth, args.spectral_samples),
        detector=detector,
        photons=photons,
        optical_axis=axis,
    )
    rng = np.random.default_rng(args.seed)
    frames = model.frames(pupil, args.phase_steps or None, rng, support)
    for frame in frames:
        if frame.extra.get("NSATUR"):
            # A warning, so that it reads as the command's others (tiwfs.analysis.cli.main).
            warnings.warn(
                f"{frame.extra['NSATUR']} saturated pixel(s) (full well or ADC top)", stacklevel=1
            )
    if args.phase_steps:
        write_frame_cube(args.out, frames, args.phase_steps, overwrite=True)
        what = f"cube of {len(frames)} phase-stepped frames"
    else:
        write_frame(args.out, frames[0], overwrite=True)
        what = "frame"
    print(
        f"wrote {args.out}: {args.n} x {args.n} {what}, pixel pitch {sampling.pixel_pitch:.4g} m, "
        f"pupil pixel {sampling.pupil_pixel:.4g} m"
    )
    return 0


def _option_inputs(args: argparse.Namespace) -> tuple:
    """Pupil, sampling, geometry, support and optical axis of the geometry and WFE options."""
    from tiwfs.optics.propagation.two_arm import two_arm_pupil
    from tiwfs.optics.pupil.grid import PupilGrid
    from tiwfs.optics.pupil.sampling import Geometry, Sampling

    geometry = Geometry(
        args.pupil_diameter / 2,
        args.reference_diameter / 2,
        args.baseline,
        math.radians(args.baseline_angle),
    )
    grid = PupilGrid.from_samples(args.n, args.pupil_diameter, args.pupil_samples)
    sampling = Sampling.from_pupil_pixel(args.n, args.wavelength, args.focal_length, grid.pixel)
    _check_geometry(args, geometry, sampling)
    main_opd, reference_opd = _added_opd(args, grid, geometry, args.wavelength)
    support = support_from_options(args)
    pupil = two_arm_pupil(
        args.n,
        grid.pixel,
        geometry,
        main_opd=main_opd,
        reference_opd=reference_opd,
        main_aperture=support.aperture(geometry.pupil_radius),
        amplitude_ratio=args.amplitude_ratio,
        oversample=args.oversample,
    )
    axis = None if args.crpix is None else (args.crpix[1] - 1, args.crpix[0] - 1)
    return pupil, sampling, geometry, support, axis, args.amplitude_ratio


def _design_inputs(args: argparse.Namespace) -> tuple:
    """``tiwfs simulate DESIGN.toml``: the traced layout's pupil at each phase step (its own
    geometry, wavelength, focal length and support), the sampling, and no axis offset."""
    from tiwfs.configurations.design_file import load_design
    from tiwfs.optics.pupil.grid import PupilGrid
    from tiwfs.optics.pupil.sampling import Sampling
    from tiwfs.optics.raytrace.paraxial import first_order

    check_kind(args.design, "layout design")
    layout = load_design(args.design, limits(args))
    arms = layout.arms
    if args.bandwidth is not None and args.bandwidth > arms.wavelength:
        raise ValueError(
            f"--bandwidth {args.bandwidth:g} m must not exceed the wavelength "
            f"{arms.wavelength:g} m of {args.design}"
        )
    geometry = arms.geometry
    grid = PupilGrid.from_samples(args.n, 2 * geometry.pupil_radius, args.pupil_samples)
    focal = first_order(arms.main, arms.wavelength).efl
    sampling = Sampling.from_pupil_pixel(args.n, arms.wavelength, focal, grid.pixel)
    _check_geometry(args, geometry, sampling)
    name, current, _, _ = layout.actuator()
    main_opd, reference_opd = _added_opd(args, grid, geometry, arms.wavelength)
    x, y = grid.coordinates()
    bx, by = geometry.baseline_vector
    reference_opd = reference_opd(x - bx, y - by)

    def pupil_at(step: float):
        """The design's pupil with the path actuator moved by ``step`` radians, plus the
        Zernike and WFE options on each arm where it transmits."""
        delay = step * arms.wavelength / (2 * math.pi)
        stepped = layout.with_settings(**{name: current + delay}) if step else layout
        pupil = stepped.arms.pupil(args.n, grid.pixel, args.oversample)
        return replace(
            pupil,
            main=_with_added(pupil.main, main_opd),
            reference=_with_added(pupil.reference, reference_opd),
        )

    return pupil_at, sampling, geometry, layout.telescope.support, None, arms.amplitude_ratio


def _added_opd(args: argparse.Namespace, grid, geometry, wavelength: float) -> tuple:
    """The OPD (m) of ``--zernike`` plus ``--wfe`` on ``grid``, and the reference arm's
    ``--reference-zernike`` as a function of coordinates about the reference centre."""
    from tiwfs.optics.io.fits_io import read_wfe
    from tiwfs.optics.pupil.zernike import synthesize

    x, y = grid.coordinates()
    terms = parse_zernike(args.zernike, args.zernike_unit, wavelength)
    main_opd = synthesize(terms, x, y, geometry.pupil_radius)
    if args.wfe:
        main_opd = main_opd + read_wfe(args.wfe).on_grid(grid)
    reference_terms = parse_zernike(args.reference_zernike, args.zernike_unit, wavelength)

    def reference_opd(rx, ry):
        return synthesize(reference_terms, rx, ry, geometry.reference_radius)

    return main_opd, reference_opd


def _with_added(arm, opd):
    """``arm`` with ``opd`` (m) added where it transmits (the arms' OPDs never leak)."""
    import numpy as np

    return replace(arm, opd=arm.opd + np.where(arm.amplitude > 0, opd, 0.0))


def _check_geometry(args: argparse.Namespace, geometry, sampling) -> None:
    """The baseline the frames need: ``B > 3R + r`` for one frame (eq. 14; ``--allow-overlap``
    warns instead), ``B > R + r`` for a phase-stepped cube, whose combination cancels the
    central OTF term."""
    from tiwfs.optics.retrieval.lobe_sources import FrameLobe, PhaseSteppedLobe

    source = PhaseSteppedLobe if args.phase_steps else FrameLobe
    source.check_geometry(geometry, sampling, args.allow_overlap)


def _detector(args: argparse.Namespace, geometry, amplitude_ratio: float) -> tuple:
    """The detector of the options and the photons per frame (both arms collect: the
    reference with ``C_A = amplitude_ratio``); ``(None, None)`` (a noiseless frame) when no
    flux is given."""
    from tiwfs.optics.propagation.detector import Detector
    from tiwfs.optics.propagation.source import collecting_area, photons_per_frame

    if args.photons is None and args.magnitude is None:
        return None, None
    photons = args.photons
    if photons is None:
        photons = photons_per_frame(
            args.magnitude,
            args.band,
            collecting_area(geometry, amplitude_ratio),
            args.exposure,
            throughput=args.throughput,
            bandwidth_fraction=args.filter_width,
        )
    detector = Detector(
        quantum_efficiency=args.qe,
        read_noise=args.read_noise,
        dark_current=args.dark_current,
        exposure=args.exposure,
        full_well=args.full_well,
        gain=args.gain,
        adc_bits=args.adc_bits,
        bias=args.bias,
        pixel_mtf=not args.no_pixel_mtf,
    )
    return detector, photons
