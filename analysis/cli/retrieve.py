"""``tiwfs retrieve``: the WFE map of a FITS frame or phase-stepped cube."""

from __future__ import annotations

import argparse
import json
import warnings

from tiwfs.analysis.cli.options import (
    METHOD_NAMES,
    UNWRAP_CHOICES,
    UNWRAP_HELP,
    apodization,
    bounded_length,
    geometry_options,
    limits,
    output_file,
    refuse_overwriting_input,
    regularization,
    support_from_options,
    support_options,
)


def register(commands) -> None:
    """Add the command's parser to ``commands`` (an argparse sub-parsers action)."""
    retrieve = commands.add_parser(
        "retrieve",
        help="retrieve the WFE of a FITS frame",
        description="Retrieve the WFE map of a FITS frame or phase-stepped cube. The geometry "
        "(wavelength, focal length, pixel pitch, R, r, B, baseline angle, optical axis) and the "
        "main pupil support are read from the frame's header (docs/conventions.md); an option "
        "given here overrides its header keyword.",
    )
    retrieve.add_argument("frame", help="FRAME.fits with the keywords of docs/conventions.md")
    retrieve.add_argument(
        "--out", type=output_file, help="WFE.fits to write (metres, NaN outside the pupil)"
    )
    retrieve.add_argument("--unwrap", default="auto", choices=UNWRAP_CHOICES, help=UNWRAP_HELP)
    retrieve.add_argument("--json", action="store_true", help="print the summary as JSON")
    retrieve.add_argument(
        "--method",
        default="plain",
        choices=METHOD_NAMES,
        help="plain: eq. 17; deconvolve: solve eq. 15 on the known pupil support; "
        "phase-shift: a cube of reference-arm phase steps (tiwfs simulate --phase-steps); "
        "phase-shift-deconvolve: both, rim-free down to B > R + r",
    )
    retrieve.add_argument(
        "--regularization",
        type=regularization,
        default="auto",
        help="deconvolving methods' Tikhonov weight: wiener, the frame's Wiener ratio (noise / "
        "signal power); discrepancy, Morozov's rule (data residual = the frame's noise energy, "
        "a few solves; better on smooth wavefronts at high flux, docs/methods.md 2.3); auto, "
        "on a noisy frame whichever of the two, or the weight between them (their geometric "
        "mean), the guard estimates best (the Wiener ratio on a noiseless one); or a fixed "
        "number >= 0",
    )
    retrieve.add_argument(
        "--apodization",
        type=apodization,
        default="auto",
        help="Tukey taper fraction in [0, 1] for a detector that truncates the PSF wings "
        "(0.5 halved their error in the tests; 0: none); auto: 0.5 where a deconvolution's "
        "first frame shows the truncation's leak above its noise, else none",
    )
    retrieve.add_argument(
        "--calibration-frame",
        default=None,
        help="deconvolving methods: a FITS frame (or cube) of a flat wavefront through the "
        "same instrument; the reference kernel (centre, radius, edge) is fitted to it, then "
        "the frame is solved with that kernel (default: fitted to the frame itself)",
    )
    retrieve.add_argument(
        "--no-self-calibration",
        action="store_true",
        help="deconvolving methods: keep the header's reference geometry, fit nothing",
    )
    retrieve.add_argument(
        "--no-interior",
        action="store_true",
        help="deconvolving methods: keep the solve's map inside R - r everywhere, not the "
        "smooth-phase inversion of the reference disk's average where the phase is smooth",
    )
    retrieve.add_argument(
        "--pixel-pitch",
        type=bounded_length("--pixel-pitch"),
        default=None,
        help="m, or with a unit ('13 um'); default: the frame's PIXSCALE",
    )
    geometry_options(retrieve, required=False)
    support_options(retrieve)
    retrieve.set_defaults(run=run)


OVERRIDES = {
    "wavelength": "WAVELEN",
    "focal_length": "FOCALLEN",
    "pixel_pitch": "PIXSCALE",
    "pupil_diameter": "PUPDIAM",
    "reference_diameter": "REFDIAM",
    "baseline": "BASELINE",
    "baseline_angle": "BASEANGL",
}


def _warn_saturation(frames) -> None:
    """Warn of saturated pixels: the NSATUR card's count, else a clipped peak in the data."""
    from tiwfs.optics.io.frame import clipped_pixels

    recorded = frames[0].extra.get("NSATUR", 0)
    found = sum(clipped_pixels(frame.data) for frame in frames)
    if recorded or found:
        origin = "NSATUR" if recorded else "a flat-topped peak in the data"
        # A warning, so that it reads as the command's others (tiwfs.analysis.cli.main).
        warnings.warn(
            f"the frame has {int(recorded or found)} saturated pixel(s) ({origin}): "
            "clipped intensities bias the OTF",
            stacklevel=1,
        )


def run(args: argparse.Namespace) -> int:
    from tiwfs.optics.evaluation.metrics import ptv, rms
    from tiwfs.optics.io.fits_io import read_frame, read_frame_cube, write_wfe
    from tiwfs.optics.retrieval.options import RetrievalOptions
    from tiwfs.optics.retrieval.retriever import Retriever

    refuse_overwriting_input(args.out, frame=args.frame)
    overrides = {key: getattr(args, name) for name, key in OVERRIDES.items()}
    overrides = {key: value for key, value in overrides.items() if value is not None}
    if args.crpix is not None:
        overrides.update(CRPIX1=args.crpix[0], CRPIX2=args.crpix[1])
    stepped = args.method in ("phase-shift", "phase-shift-deconvolve")
    if stepped:
        frames, steps = read_frame_cube(args.frame, overrides, limits(args))
        frame = frames[0]
    else:
        frame = read_frame(args.frame, overrides, limits(args))
    # The pupil support: options first, then what the frame header recorded, else a disk.
    support = support_from_options(args, frame.support)
    options = RetrievalOptions(
        support=support.aperture(frame.geometry.pupil_radius),
        unwrap=args.unwrap,
        apodization=args.apodization,
        allow_overlap=args.allow_overlap,
        regularization=args.regularization,
        self_calibration=not args.no_self_calibration,
        interior=not args.no_interior,
    )
    if stepped:
        retriever = Retriever.for_frames(frames, steps, args.method, options=options)
    else:
        retriever = Retriever.for_frame(frame, args.method, options=options)
    if args.calibration_frame is not None:
        # The retriever's first frame fits its kernel; later frames keep it.
        if not retriever.method.endswith("deconvolve"):
            raise ValueError(
                f"--calibration-frame fits the deconvolution's reference kernel: --method must "
                f"be deconvolve or phase-shift-deconvolve, got {args.method!r}"
            )
        if stepped:
            retriever.retrieve(read_frame_cube(args.calibration_frame, overrides, limits(args))[0])
        else:
            retriever.retrieve(read_frame(args.calibration_frame, overrides, limits(args)))
    result = retriever.retrieve(frames if stepped else frame)
    # After the retrieval: a frame that is refused needs no warning besides its error.
    _warn_saturation(frames if stepped else [frame])
    # What the map was computed with: the frame's taper, the deconvolution's model and kernel.
    record = {"TAPER": (result.apodization, "Tukey fraction the frame was tapered by")}
    if result.acceptance is not None:
        record.update(result.acceptance.cards())
    if result.calibration is not None:
        record.update(result.calibration.cards())
    if args.out:
        write_wfe(
            args.out,
            result.wfe,
            result.pixel,
            result.center,
            result.wavelength,
            result.method,
            overwrite=True,
            requested_method=result.requested_method,
            outcome=None if result.acceptance is None else result.acceptance.outcome,
            record=record,
        )
    summary = {
        "frame": str(args.frame),
        "method": result.method,
        "requested_method": result.requested_method,
        "fell_back": result.fell_back,
        "unwrap": result.unwrap,
        "apodization": result.apodization,
        "wavelength_m": result.wavelength,
        "pupil_pixel_m": result.pixel,
        "map_shape": list(result.wfe.shape),
        "pupil_pixels": int(result.mask.sum()),
        "ptv_m": ptv(result.wfe, result.mask),
        "rms_m": rms(result.wfe, result.mask),
    }
    # The map's weight at the top level only where the map was made with it; the judged
    # deconvolution's weight is the guard's, also on a fallback to the plain map.
    if result.regularization is not None and not result.fell_back:
        summary["regularization"] = result.regularization
    if args.out:
        summary["wrote"] = str(args.out)
    if result.acceptance is not None:
        summary["guard"] = result.acceptance.summary()
        summary["guard"]["regularization"] = result.regularization
    if result.calibration is not None:
        summary["calibration"] = result.calibration.as_dict()
        summary["calibration"]["frame"] = str(args.calibration_frame or args.frame)
    summary["ptv_waves"] = summary["ptv_m"] / result.wavelength
    summary["rms_waves"] = summary["rms_m"] / result.wavelength
    if args.json:
        print(json.dumps(summary, indent=2))
    else:
        # Say what was computed: a deconvolving method's line differs from the plain one's.
        tau = result.regularization
        weight = "" if tau is None or result.fell_back else f" (regularization {tau:.3g})"
        if result.acceptance is not None and not result.fell_back:
            verdict = result.acceptance
            weight += f", {verdict.reference_model} model, {verdict.kernel} reference"
            weight += f", interior {verdict.interior}"
        print(
            f"{args.frame}: PTV {summary['ptv_waves']:.4f} waves, RMS {summary['rms_waves']:.4f} "
            f"waves ({summary['rms_m'] * 1e9:.2f} nm) over {summary['pupil_pixels']} pixels; "
            f"method: {result.method}{weight}; unwrap: {result.unwrap}"
            + (f"; wrote {args.out}" if args.out else "")
        )
        if result.fell_back:
            print(
                f"method: {result.method} (requested {result.requested_method}: the "
                "deconvolution was not kept)"
            )
    return 0
