"""The forward model's frame time against its floor and a peer, timed in one run.

Run from the repository root::

    .venv/bin/python benchmarks/bench_forward.py [rounds]

Table 1 case 1 (1024 x 1024 frame, 129-pixel pupil, reference at 1 m): the noiseless frame of
the aberrated two-arm pupil by

* one complex64 ``scipy.fft.fft2`` of 1024 x 1024 with all workers: the floor that an
  unpruned single-precision transform cannot beat;
* tiwfs: ``ForwardModel.intensity`` with its propagator built (the pruned transform of
  :mod:`tiwfs.optics.propagation.fourier`, the single-precision field of the support box);
* HCIPy (optional, skipped when absent) at its best set-up: its matrix Fourier transform
  (``FraunhoferPropagator``) from a pupil grid cropped to the bounding box of both arms onto
  the same 1024 x 1024 detector, and the same field.

The floor and tiwfs are called in turn, round after round, so that the load of a shared machine
falls on both alike; then tiwfs and HCIPy, in rounds of their own (HCIPy's matrix products slow
whatever runs next).  Each table gives medians and the median of the per-round ratios.
HCIPy's frame is also compared with ours (peak-normalised), so that the timing is of the same
image.  Timings are printed, never asserted.
"""

from __future__ import annotations

import os
import platform
import sys
from collections.abc import Callable

import numpy as np
import scipy
import scipy.fft as sfft

from tiwfs.analysis.bench.timing import interleaved_seconds, ratio_table
from tiwfs.analysis.paper.cases import CASES, build_input
from tiwfs.optics.propagation.forward import ForwardModel
from tiwfs.optics.propagation.two_arm import two_arm_pupil


def hcipy_frame_function(pupil, sampling) -> tuple[Callable[[], np.ndarray], np.ndarray] | None:
    """HCIPy's frame of ``pupil`` (a callable for the timing, and the frame), or None."""
    try:
        import hcipy
    except ImportError:
        return None
    cropped = pupil.cropped()
    rows, cols = cropped.region
    shape = (cols.stop - cols.start, rows.stop - rows.start)  # HCIPy's dims are (x, y)
    pixel = pupil.pixel
    # The box's centre relative to the pupil origin (index n // 2); the detector's origin on
    # pixel n // 2 too (an even uniform grid centres between pixels: shift half a pitch).
    n = sampling.n
    centre = [
        ((cols.start + cols.stop - 1) / 2 - n // 2) * pixel,
        ((rows.start + rows.stop - 1) / 2 - n // 2) * pixel,
    ]
    grid = hcipy.make_uniform_grid(shape, [shape[0] * pixel, shape[1] * pixel], centre)
    pitch = sampling.pixel_pitch
    focal_grid = hcipy.make_uniform_grid([n, n], [n * pitch, n * pitch], [-pitch / 2] * 2)
    propagator = hcipy.FraunhoferPropagator(grid, focal_grid, focal_length=sampling.focal_length)
    field = hcipy.Field(cropped.field(sampling.wavelength).ravel(), grid)
    wavefront = hcipy.Wavefront(field, sampling.wavelength)

    def frame() -> np.ndarray:
        return propagator.forward(wavefront).power

    return frame, np.asarray(frame()).reshape(n, n)


def main(rounds: int = 40) -> int:
    case = CASES[0]
    sampling = case.sampling
    pupil = two_arm_pupil(
        sampling.n, case.pupil_pixel, case.geometry, main_opd=build_input(case).wfe
    )
    model = ForwardModel(sampling)
    ours = model.intensity(pupil)
    rng = np.random.default_rng(0)
    square = (rng.standard_normal(ours.shape) + 1j * rng.standard_normal(ours.shape)).astype(
        np.complex64
    )
    floor, tiwfs = "complex64 fft2 1024^2, all workers (floor)", "tiwfs ForwardModel.intensity"
    print(
        f"forward model, Table 1 case 1 ({sampling.n}^2 frame), {rounds} interleaved rounds; "
        f"{os.cpu_count()} cores ({platform.processor() or platform.machine()}), numpy "
        f"{np.__version__}, scipy {scipy.__version__}"
    )
    ours_call = lambda: model.intensity(pupil)  # noqa: E731
    # The floor and tiwfs alone first: HCIPy's matrix products (OpenBLAS threads, large
    # arrays) slow whatever runs next, so the peer is timed against tiwfs in its own rounds.
    functions = {floor: lambda: sfft.fft2(square, workers=-1), tiwfs: ours_call}
    print(ratio_table(interleaved_seconds(functions, rounds), {"/ floor": floor}))
    peer = hcipy_frame_function(pupil, sampling)
    if peer is None:
        print("HCIPy not installed: no peer timed (pip install -e '.[hcipy]')")
        return 0
    frame, image = peer
    functions = {tiwfs: ours_call, "HCIPy 0.7 FraunhoferPropagator, cropped grid": frame}
    print(ratio_table(interleaved_seconds(functions, rounds), {"/ tiwfs": tiwfs}))
    mismatch = np.abs(image / image.max() - ours / ours.max()).max()
    print(f"HCIPy's frame against ours, peak-normalised: max |difference| {mismatch:.1e}")
    return 0


if __name__ == "__main__":
    sys.exit(main(*(int(a) for a in sys.argv[1:2])))
