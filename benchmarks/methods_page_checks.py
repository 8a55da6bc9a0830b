"""The measurements docs/methods.md quotes from runs, rerun (a script, not a test).

Run from the repository root (HCIPy comes with the test extra)::

    python benchmarks/methods_page_checks.py [--skip-hcipy]

Errors are RMS in waves against the true WFE, piston removed; "full" is over the map's own
support, "inner" farther than r from its edge (or inside R - r).  Each map is the one the
user gets: where the acceptance guard fell back, the plain map, and the line says so.

1. **A detector that truncates the PSF wings** (methods.md §1 "Apodization", §2.5 table †):
   the set-up of ``tests/optics/retrieval/test_deconvolution.py`` (256 pixels, a 40-pixel
   pupil, R = 0.2 m, r = 0.04 m, B = 0.7 m, 633 nm, Zernike 5/8/11 = 40/60/30 nm), the frame
   the central quarter of a frame twice as wide; plain and ``deconvolve`` (kernel
   ``oversample=2``), without and with ``apodization=0.5``.
2. **A reference-arm tilt of 0.1 wave PTV at 30 degrees** (§2.5 table †), the same set-up on
   the full frame: plain, ``deconvolve`` with the flat-reference model
   (``self_calibration=False``), and with the tilt estimated from the frame
   (``estimate_reference_tilt``) then passed as ``reference_tilt``.
3. **Header errors on 1024^2 frames** (§2.5 "Header errors, measured"): the frames of
   ``tests/optics/retrieval/test_deconvolution_instrument.py`` (``tiwfs simulate
   --oversample 8``: R = 0.25 m, r = 0.025 m, B = 1 m, 1 um, 129 pupil pixels), retrieved by
   ``deconvolve`` with a header whose BASELINE is 1 % or REFDIAM 10 % off, without the fit
   (``self_calibration=False``) and with it (the fitted value), errors full / inner.
4. **Two further HCIPy geometries** (§2.5 "Cross-validation on HCIPy's frames"): HCIPy's
   frames (``tests/hcipy_frames.py``) with R = 0.2 m, r = 0.03 m, B = 0.78 m, 1.55 um on
   512^2 (7.4 um pixels), and R = 0.4 m, r = 0.03 m, B = 1.5 m, 0.65 um on 768^2 (1.61 um
   pixels), F = 12 m, circular and obscured (+ 4 spiders), noiseless and at 1e9 photons;
   the deconvolution with the default regularisation and with ``regularization=
   "discrepancy"``.
"""

from __future__ import annotations

import argparse
import math
import sys
import warnings
from dataclasses import replace
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))
from instrument_frames import full_and_inner  # noqa: E402

from tiwfs.optics.propagation.imaging import psf  # noqa: E402
from tiwfs.optics.propagation.two_arm import two_arm_pupil  # noqa: E402
from tiwfs.optics.pupil.sampling import Geometry, Sampling  # noqa: E402
from tiwfs.optics.pupil.zernike import synthesize  # noqa: E402
from tiwfs.optics.retrieval.reference.calibration import estimate_reference_tilt  # noqa: E402
from tiwfs.optics.retrieval.retriever import Retriever  # noqa: E402

# Set-up of tests/optics/retrieval/test_deconvolution.py (sections 1 and 2).
N, PIXEL, WAVELENGTH, FOCAL = 256, 0.01, 633e-9, 5.0
RADIUS, REF_RADIUS = 0.2, 0.04
GEOMETRY = Geometry(RADIUS, REF_RADIUS, 0.7)
SAMPLING = Sampling.from_pupil_pixel(N, WAVELENGTH, FOCAL, PIXEL)


def aberration(x, y):
    return synthesize({5: 40e-9, 8: 60e-9, 11: 30e-9}, x, y, RADIUS)


def waves_error(result, truth=aberration, wavelength=WAVELENGTH) -> float:
    """RMS (waves) of the map minus the truth over the map's support, piston removed."""
    x, y = np.meshgrid(result.x, result.y)
    diff = (result.wfe - truth(x, y))[result.mask] / wavelength
    return float(np.std(diff - diff.mean()))


def kept(result) -> str:
    return "plain map (fell back)" if result.fell_back else "solved map"


def quietly(function, *args, **kwargs):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return function(*args, **kwargs)


def truncating_detector() -> None:
    print("1. Detector truncating the PSF wings (central quarter of a 2x wider frame)")
    wide = Sampling.from_pupil_pixel(2 * N, WAVELENGTH, FOCAL, PIXEL / 2)
    full = psf(two_arm_pupil(2 * N, PIXEL / 2, GEOMETRY, main_opd=aberration), wide)
    frame = full[N // 2 : N + N // 2, N // 2 : N + N // 2].astype(np.float64)
    print(f"   light kept {100 * frame.sum() / full.sum():.1f} %")
    for taper in (0.0, 0.5):
        plain = Retriever(GEOMETRY, SAMPLING, apodization=taper).retrieve(frame)
        solver = Retriever(GEOMETRY, SAMPLING, "deconvolve", oversample=2, apodization=taper)
        solved = quietly(solver.retrieve, frame)
        print(
            f"   apodization {taper}: plain lambda/{1 / waves_error(plain):.0f}; deconvolve "
            f"lambda/{1 / waves_error(solved):.0f} ({kept(solved)}, relative residual "
            f"{solver.solver.last_residual:.2g})"
        )


def reference_tilt() -> None:
    print("2. Reference-arm tilt, 0.1 wave PTV across the reference at 30 degrees")
    slope = 0.1 * WAVELENGTH / (2 * REF_RADIUS)
    sx, sy = slope * math.cos(math.pi / 6), slope * math.sin(math.pi / 6)
    pupil = two_arm_pupil(
        N, PIXEL, GEOMETRY, main_opd=aberration, reference_opd=lambda x, y: sx * x + sy * y
    )
    frame = psf(pupil, SAMPLING).astype(np.float64)
    plain = Retriever(GEOMETRY, SAMPLING).retrieve(frame)
    naive = Retriever(GEOMETRY, SAMPLING, "deconvolve", self_calibration=False)
    flat = quietly(naive.retrieve, frame)
    estimate = estimate_reference_tilt(naive, frame)
    calibrated = Retriever(GEOMETRY, SAMPLING, "deconvolve", reference_tilt=estimate)
    tilted = quietly(calibrated.retrieve, frame)
    print(
        f"   plain lambda/{1 / waves_error(plain):.0f}; flat-reference model "
        f"lambda/{1 / waves_error(flat):.0f} ({kept(flat)}); estimated tilt (slope "
        f"{100 * (math.hypot(*estimate) / slope - 1):+.2f} %, angle "
        f"{math.degrees(math.atan2(estimate[1], estimate[0])):.2f} deg), then "
        f"lambda/{1 / waves_error(tilted):.0f} ({kept(tilted)})"
    )


def header_errors() -> None:
    print("3. Header errors, 1024^2 frames (tiwfs simulate --oversample 8)")
    wavelength, radius, ref_radius = 1e-6, 0.25, 0.025
    geometry = Geometry(radius, ref_radius, 1.0)
    pixel = 2 * radius / 128
    sampling = Sampling.from_pupil_pixel(1024, wavelength, 5.0, pixel)
    terms = {4: 0.10, 5: 0.15, 7: 0.08, 11: 0.05}

    def opd(x, y):
        return synthesize({j: v * wavelength for j, v in terms.items()}, x, y, radius)

    pupil = two_arm_pupil(1024, pixel, geometry, main_opd=opd, oversample=8)
    frame = psf(pupil, sampling).astype(np.float64)

    def errors(result) -> str:
        full, inner = full_and_inner(result, opd, radius, ref_radius, wavelength)
        return f"{full:.4f} / {inner:.4f}"

    right = quietly(Retriever(geometry, sampling, "deconvolve").retrieve, frame)
    print(f"   the right header: {errors(right)} (full / inner)")
    headers = {
        "BASELINE + 1 %": replace(geometry, baseline=1.01),
        "BASELINE - 1 %": replace(geometry, baseline=0.99),
        "REFDIAM + 10 %": replace(geometry, reference_radius=1.1 * ref_radius),
        "REFDIAM - 10 %": replace(geometry, reference_radius=0.9 * ref_radius),
    }
    print("   | header | without the fit: error | fitted | with the fit: error |")
    for label, header in headers.items():
        unfitted = quietly(
            Retriever(header, sampling, "deconvolve", self_calibration=False).retrieve, frame
        )
        note = " (plain map, fell back)" if unfitted.fell_back else ""
        fitted = quietly(Retriever(header, sampling, "deconvolve").retrieve, frame)
        fit = fitted.calibration
        if label.startswith("BASELINE"):
            value = f"B = {fit.baseline:.7f} m"
        else:
            change = 100 * (fit.radius / fit.nominal_radius - 1)
            value = f"r = {1e3 * fit.radius:.2f} mm ({change:+.2f} %)"
        print(f"   | {label} | {errors(unfitted)}{note} | {value} | {errors(fitted)} |")


def hcipy_geometries() -> None:
    import hcipy_frames
    from hcipy_frames import HcipySetup

    print("4. Two further HCIPy geometries (errors full / inner, waves)")
    geometries = {
        "R 0.2 m, r 0.03 m, B 0.78 m, 1.55 um, 512^2": HcipySetup(
            n=512, radius=0.2, ref_radius=0.03, baseline=0.78, wavelength=1.55e-6, pitch=7.4e-6
        ),
        "R 0.4 m, r 0.03 m, B 1.5 m, 0.65 um, 768^2": HcipySetup(
            n=768, radius=0.4, ref_radius=0.03, baseline=1.5, wavelength=0.65e-6, pitch=1.61e-6
        ),
    }
    for label, base in geometries.items():
        print(f"   {label} (pupil pixel {1e3 * base.pupil_pixel:.2f} mm)")
        for photons in (None, 1e9):
            for aperture in ("circular", "obscured"):
                setup = replace(base, aperture=aperture, photons=photons)
                frame = hcipy_frames.frame(setup)
                cells = []
                for settings in ({}, {"regularization": "discrepancy"}):
                    solver = hcipy_frames.retriever(setup, "deconvolve", **settings)
                    result = quietly(solver.retrieve, frame)
                    full, inner = hcipy_frames.errors(result, setup)
                    fell = ", fell back" if result.fell_back else ""
                    cells.append(f"{full:.4f} / {inner:.4f}{fell}")
                light = "noiseless" if photons is None else f"{photons:.0e} photons"
                print(f"     {aperture}, {light}: default {cells[0]}; discrepancy {cells[1]}")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--skip-hcipy", action="store_true", help="leave out section 4")
    args = parser.parse_args()
    truncating_detector()
    reference_tilt()
    header_errors()
    if not args.skip_hcipy:
        hcipy_geometries()


if __name__ == "__main__":
    main()
