"""The deconvolution's transforms, stopping tolerance and phase-shifted use (a script, not a test).

Run from the repository root::

    python benchmarks/bench_deconvolution.py

Four tables, quoted by docs/methods.md (§2.4, §3.6, §2.8 and the weighted solve's section):

1. Iterations and whole-pupil difference RMS against the stopping ``tolerance``, on the four
   cases and on the grey-edged frame of ``tests/optics/retrieval/test_deconvolution.py``.
2. Phase shifting alone and with the deconvolution at B = 1.75 R (the set-up of
   ``tests/optics/retrieval/test_retrieval_methods.py``), noiseless, segmented and with photon
   noise.
3. Time per 1024^2 frame of ``tiwfs paper``'s four cases (no unwrapping) for each FFT
   back-end of the solver, the back-ends interleaved frame by frame so that a change in the
   host's speed hits them alike; median of the last 12 of 14 frames each.
4. The weighted solve (``ConjugateGradients.weighted_solve``, the default) against PCG
   from the plain estimate (``weighted_floor = None``, the method before) on the four cases:
   ms per frame (no unwrapping; interleaved, median of 15 rounds), the median of the
   per-round ratios, iterations, the solve that made the map and the error against the
   truth (waves RMS, unwrapped, the "DECONVOLVED DIFF" of ``tiwfs paper``).

``python benchmarks/bench_deconvolution.py --weighted`` prints table 4 alone.
"""

from __future__ import annotations

import numpy as np

from tiwfs.analysis.bench.arguments import script_parser
from tiwfs.analysis.bench.timing import call_seconds, interleaved_seconds
from tiwfs.analysis.paper.cases import CASES, simulate_case
from tiwfs.optics.evaluation.truth import compare_to_truth, on_retrieval_grid
from tiwfs.optics.propagation.forward import ForwardModel
from tiwfs.optics.propagation.imaging import propagator
from tiwfs.optics.propagation.two_arm import two_arm_pupil
from tiwfs.optics.pupil.apertures import HexSegmentedPupil
from tiwfs.optics.pupil.sampling import Geometry, Sampling
from tiwfs.optics.pupil.zernike import synthesize
from tiwfs.optics.retrieval import fft_plans
from tiwfs.optics.retrieval.conjugate_gradients import ConjugateGradients
from tiwfs.optics.retrieval.retriever import Retriever

TOLERANCES = (4e-3, 3e-3, 2.5e-3, 2e-3)


def backend_table() -> None:
    backends = ["fftw", "fftw-measure", "scipy"] if fft_plans.pyfftw else ["scipy"]
    print("\n3. ms per frame (median), iterations; back-ends interleaved")
    print(f"{'case':>4} {'grid':>10} " + " ".join(f"{name:>16}" for name in backends))
    for case in CASES:
        truth, _, frame = simulate_case(case)
        solvers = {
            name: Retriever.for_frame(
                frame, "deconvolve", support=truth.aperture, unwrap="none", fft_backend=name
            )
            for name in backends
        }
        times = {name: [] for name in backends}
        for _ in range(14):
            for name, solver in solvers.items():
                times[name] += call_seconds(lambda s=solver, f=frame: s.retrieve(f), 1, 0)
        cells = [
            f"{np.median(times[name][2:]) * 1e3:9.1f} ({solvers[name].solver.last_iterations:3d})"
            for name in backends
        ]
        shape = "x".join(str(v) for v in solvers[backends[0]].solver.shape)
        print(f"{case.number:>4} {shape:>10} " + " ".join(f"{c:>16}" for c in cells))


def _grey_edged_frame():
    """The grey-edged frame of the deconvolution tests: 40-px pupil, 4x sub-pixel edges."""
    radius, pixel, wavelength, n = 0.2, 0.01, 633e-9, 256
    geometry = Geometry(radius, 0.04, 0.7)
    sampling = Sampling.from_pupil_pixel(n, wavelength, 5.0, pixel)

    def opd(x, y):
        return synthesize({5: 40e-9, 8: 60e-9, 11: 30e-9}, x, y, radius)

    pupil = two_arm_pupil(n, pixel, geometry, main_opd=opd, oversample=4)
    frame = propagator(pupil, sampling).intensity(pupil.field(wavelength, pupil.support))
    return geometry, sampling, frame.astype(np.float64), opd


def tolerance_table() -> None:
    print("1. iterations, whole-pupil difference RMS (lambda/x) against tolerance")
    cases = [(case, *simulate_case(case)[::2]) for case in CASES]
    geometry, sampling, grey, opd = _grey_edged_frame()
    print(f"{'tolerance':>9} " + " ".join(f"{'case ' + str(c.number):>13}" for c, _, _ in cases)
          + f" {'grey-edged':>13}")  # fmt: skip
    for tolerance in TOLERANCES:
        cells = []
        for case, truth, frame in cases:
            retriever = Retriever.for_frame(
                frame, "deconvolve", support=truth.aperture, tolerance=tolerance
            )
            result = retriever.retrieve(frame)
            reference = on_retrieval_grid(truth.wfe, case.pupil_pixel, result)
            error = compare_to_truth(reference, result).difference_rms / case.wavelength
            cells.append(f"{retriever.solver.last_iterations:3d}, l/{1 / error:5.0f}")
        retriever = Retriever(geometry, sampling, "deconvolve", oversample=4, tolerance=tolerance)
        result = retriever.retrieve(grey)
        x, y = np.meshgrid(result.x, result.y)
        difference = result.wfe[result.mask] - opd(x, y)[result.mask]
        error = np.std(difference - difference.mean()) / sampling.wavelength
        cells.append(f"{retriever.solver.last_iterations:3d}, l/{1 / error:5.0f}")
        print(f"{tolerance:>9.1e} " + " ".join(f"{c:>13}" for c in cells))


def phase_shift_table() -> None:
    print("\n2. B = 1.75 R, 4 steps: whole-pupil RMS (lambda/x), iterations")
    n, pixel, wavelength = 256, 0.01, 1.0e-6
    sampling = Sampling.from_pupil_pixel(n, wavelength, 20.0, pixel)
    radius = 20 * pixel
    geometry = Geometry(radius, 2.5 * pixel, 35 * pixel)
    steps = np.arange(4) * np.pi / 2
    segmented = HexSegmentedPupil.inscribed(radius, rings=1, gap=pixel)
    pistons = wavelength * np.array([0.0, 0.3, 0.15, -0.2, -0.35, -0.1, 0.25])

    def zernike_opd(x, y):
        return synthesize({4: 0.06e-6, 6: -0.04e-6, 7: 0.03e-6, 11: 0.02e-6}, x, y, radius)

    def segment_opd(x, y):
        return segmented.segment_opd(x, y, pistons)

    def cube(opd, aperture):
        pupil = two_arm_pupil(n, pixel, geometry, main_opd=opd, main_aperture=aperture)
        return np.stack(ForwardModel(sampling).images(pupil, steps))

    def error(result, opd):
        x, y = np.meshgrid(result.x, result.y)
        difference = result.wfe[result.mask] - opd(x, y)[result.mask]
        return np.std(difference - difference.mean()) / wavelength

    rng = np.random.default_rng(5)
    clean = cube(zernike_opd, None)
    rows = [("noiseless", clean, zernike_opd, None), ("7 segments", cube(segment_opd, segmented),
            segment_opd, segmented)]  # fmt: skip
    for photons in (1e8, 1e10):
        noisy = np.stack([rng.poisson(f / f.sum() * photons) for f in clean]).astype(np.float32)
        rows.append((f"{photons:.0e} photons/frame", noisy, zernike_opd, None))
    print(f"{'frames':>22} {'phase shifting':>15} {'+ deconvolution':>16} {'iterations':>10}")
    for name, frames, opd, support in rows:
        shifted = Retriever(geometry, sampling, "phase-shift", steps=steps, support=support)
        solved = Retriever(
            geometry, sampling, "phase-shift-deconvolve", steps=steps, support=support
        )
        result = solved.retrieve(frames)
        print(
            f"{name:>22} {1 / error(shifted.retrieve(frames), opd):>15.0f} "
            f"{1 / error(result, opd):>16.0f} {solved.solver.last_iterations:>10d}"
        )


def weighted_table() -> None:
    print("\n4. weighted solve against PCG from the plain estimate, per 1024^2 frame")
    print(
        f"{'case':>4} {'PCG ms':>8} {'weighted ms':>12} {'ratio':>6} {'iterations':>11} "
        f"{'solve':>9} {'error PCG / weighted (waves)':>29}"
    )
    for case in CASES:
        truth, _, frame = simulate_case(case)
        solvers, errors, counts, paths = {}, {}, {}, {}
        for name, floor in (("pcg", None), ("weighted", ConjugateGradients.weighted_floor)):
            # Timed without unwrapping, as `tiwfs bench`; the error on an unwrapped map.
            timed, unwrapped = (
                Retriever.for_frame(frame, "deconvolve", support=truth.aperture, unwrap=unwrap)
                for unwrap in ("none", "auto")
            )
            timed.solver.weighted_floor = unwrapped.solver.weighted_floor = floor
            result = unwrapped.retrieve(frame)
            reference = on_retrieval_grid(truth.wfe, case.pupil_pixel, result)
            errors[name] = compare_to_truth(reference, result).difference_rms / case.wavelength
            counts[name] = unwrapped.solver.last_iterations
            paths[name] = unwrapped.solver.last_solve_path
            solvers[name] = timed
        times = interleaved_seconds(
            {name: (lambda s=s, f=frame: s.retrieve(f)) for name, s in solvers.items()}, 15
        )
        ratio = float(np.median(times["weighted"] / times["pcg"]))
        print(
            f"{case.number:>4} {np.median(times['pcg']) * 1e3:>8.1f} "
            f"{np.median(times['weighted']) * 1e3:>12.1f} {ratio:>6.2f} "
            f"{counts['pcg']:>5d} / {counts['weighted']:<3d} {paths['weighted']:>9} "
            f"{errors['pcg']:>15.5f} / {errors['weighted']:.5f}"
        )


def main(argv: list[str] | None = None) -> None:
    parser = script_parser(__doc__)
    parser.add_argument("--weighted", action="store_true", help="print table 4 alone")
    if parser.parse_args(argv).weighted:
        weighted_table()
        return
    # The back-end table last: its measured plans leave FFTW wisdom that the estimated plans
    # of later solvers of the same size would reuse, which changes their rounding.
    tolerance_table()
    phase_shift_table()
    weighted_table()
    backend_table()


if __name__ == "__main__":
    main()
