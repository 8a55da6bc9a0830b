"""The deconvolution on frames its model did not make: issue 14's table, rerun (a script).

Run from the repository root::

    python benchmarks/bench_deconvolution_robustness.py

Geometry of ``tiwfs simulate``'s defaults with the issue's choices: lambda = 1 um, D = 0.5 m,
d = 0.05 m, B = 1 m, 129 pupil pixels on a 1024 x 1024 frame, Zernike Noll 4 = 0.10,
5 = 0.15, 7 = 0.08, 11 = 0.05 waves, noiseless.  Each row gives the error RMS (waves) over
the pupil (full) and inside ``R - r`` (inner) of the plain method and of the deconvolution
(default options: the model chosen from the data), the model the deconvolution chose, and
whether its guard fell back to the plain map.  Frames:

- the simulator's own (``two_arm_pupil`` and ``psf``): binary pupil, the optical axis
  between pixels, grey edges with 2, 4 and 8 sub-pixels, and a phase-stepped cube at
  B = 0.6 m with grey edges (4 sub-pixels, steps 0, pi/2, pi, 3 pi/2);
- frames from tests/instrument_frames.py (continuous disks on a 3x finer grid):
  (b) binned to the retrieval grid, (c) propagated by MFT onto the 1024-pixel detector (a
  third of the fine grid's FFT field) with the axis at (512.37, 511.71), bare and with
  ``apodization=0.5``, (d) with the reference hole 2 % larger and 0.2 pixel off, bare and
  after ``calibrate_reference``.
"""

from __future__ import annotations

import sys
import warnings
from pathlib import Path

import numpy as np

from tiwfs.analysis.bench.arguments import script_parser
from tiwfs.optics.io.frame import Frame
from tiwfs.optics.propagation.forward import ForwardModel
from tiwfs.optics.propagation.imaging import propagator
from tiwfs.optics.propagation.two_arm import two_arm_pupil
from tiwfs.optics.pupil.sampling import Geometry, Sampling
from tiwfs.optics.pupil.zernike import synthesize
from tiwfs.optics.retrieval.reference.calibration import calibrate_reference
from tiwfs.optics.retrieval.retriever import Retriever

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))
from instrument_frames import full_and_inner, instrument_frame  # noqa: E402

WAVELENGTH, FOCAL, RADIUS, REF_RADIUS = 1e-6, 5.0, 0.25, 0.025
PIXEL = 2 * RADIUS / 128
SAMPLING = Sampling.from_pupil_pixel(1024, WAVELENGTH, FOCAL, PIXEL)
TERMS = {4: 0.10, 5: 0.15, 7: 0.08, 11: 0.05}
AXIS = (512.37, 511.71)
STEPS = np.array([0.0, 0.5, 1.0, 1.5]) * np.pi


def opd(x, y):
    return synthesize({j: v * WAVELENGTH for j, v in TERMS.items()}, x, y, RADIUS)


def row(label, frame, geometry, methods=("plain", "deconvolve"), steps=None, axis=None, **kw):
    """Print one row: each method's full / inner error, the model chosen, the guard."""
    cells = []
    for method in methods:
        retriever = Retriever(geometry, SAMPLING, method, steps=steps, optical_axis=axis, **kw)
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            result = retriever.retrieve(frame)
        full, inner = full_and_inner(result, opd, RADIUS, REF_RADIUS, WAVELENGTH)
        cells.append(f"{full:.4f} / {inner:.4f}")
    model = getattr(retriever.solver, "model", None)
    chosen = "" if model is None else str(model.sampling)
    guard = "plain map (warned)" if result.fell_back else ("warned" if caught else "")
    print(f"| {label} | {' | '.join(cells)} | {chosen} | {guard} |", flush=True)


def simulator_rows(geometry: Geometry) -> None:
    for label, oversample, axis in (
        ("binary pupil", 1, None),
        ("axis between pixels (512.5, 512.5 1-based: 511.5 0-based)", 1, (511.5, 511.5)),
        ("grey edges, 2 sub-pixels", 2, None),
        ("grey edges, 4 sub-pixels", 4, None),
        ("(a) grey edges, 8 sub-pixels", 8, None),
    ):
        pupil = two_arm_pupil(1024, PIXEL, geometry, main_opd=opd, oversample=oversample)
        field = pupil.field(WAVELENGTH, pupil.support)
        frame = propagator(pupil, SAMPLING, optical_axis=axis).intensity(field)
        row(label, frame.astype(np.float64), geometry, axis=axis)
    short = Geometry(RADIUS, REF_RADIUS, 0.6)
    pupil = two_arm_pupil(1024, PIXEL, short, main_opd=opd, oversample=4)
    cube = np.stack(ForwardModel(SAMPLING).images(pupil, STEPS)).astype(np.float64)
    methods = ("phase-shift", "phase-shift-deconvolve")
    row("phase-stepped cube, B = 0.6 m, grey edges (4)", cube, short, methods, STEPS)


def instrument_rows(geometry: Geometry) -> None:
    row("(b) 3x finer pupil, binned", instrument_frame(geometry, SAMPLING, opd), geometry)
    finite = instrument_frame(geometry, SAMPLING, opd, "finite", 3, AXIS)
    row("(c) MFT onto a finite detector, axis between pixels", finite, geometry, axis=AXIS)
    row("(c) the same, apodization=0.5", finite, geometry, axis=AXIS, apodization=0.5)
    data = instrument_frame(geometry, SAMPLING, opd, "binned", 3, None, 1.02, (0.2, 0.0))
    row("(d) reference 2 % larger, 0.2 px off", data, geometry)
    frame = Frame(data.astype(np.float32), WAVELENGTH, FOCAL, SAMPLING.pixel_pitch, geometry)
    calibrated = calibrate_reference(frame)
    result = calibrated.retriever(frame).retrieve(frame)
    full, inner = full_and_inner(result, opd, RADIUS, REF_RADIUS, WAVELENGTH)
    print(f"| (d) after calibrate_reference | | {full:.4f} / {inner:.4f} | exact | |")


def main() -> None:
    geometry = Geometry(RADIUS, REF_RADIUS, 1.0)
    print("| frame | plain full / inner | deconvolve full / inner | model | guard |")
    print("|---|---|---|---|---|")
    simulator_rows(geometry)
    instrument_rows(geometry)


if __name__ == "__main__":
    script_parser(__doc__).parse_args()  # no arguments; --help: the docstring
    main()
