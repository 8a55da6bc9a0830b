"""What counting a frame's correlated noise samples costs (a script).

    python benchmarks/bench_noise_statistics.py

The leak test (``apodization="auto"``, once per retriever) and the fringe check (per frame,
where the lobe-to-noise ratio lies between the limit's two bounds) read the photon noise's
lag correlation ``|V(m)|^2 / |V(0)|^2`` on the few columns their sets of lags span.  Per frame
size: the median milliseconds of the full ``n^2`` transform the definition needs (the
baseline, timed in the same run) against ``fft_plans.noise_correlation`` (a real FFT along x,
then the columns read), their ratio and largest difference, one whole ``FringeCheck.limit``
(the correlation and two effective-sample counts) and one whole ``truncation_leakage`` (the
leak test of a retriever's first frame, its spectrum given).
"""

from __future__ import annotations

from functools import partial

import numpy as np
import scipy.fft as sfft

from tiwfs.analysis.bench.arguments import script_parser
from tiwfs.analysis.bench.engine import median_ms
from tiwfs.optics.pupil.sampling import Geometry, Sampling
from tiwfs.optics.retrieval.fft_plans import noise_correlation
from tiwfs.optics.retrieval.instrument_model import truncation_leakage
from tiwfs.optics.retrieval.retriever import Retriever


def full_transform(variance: np.ndarray, width: int) -> np.ndarray:
    """The definition: ``|fft2(v)|^2 / |V(0)|^2`` on all ``n^2`` lags, then the columns read."""
    power = np.abs(sfft.fft2(variance, workers=1)) ** 2
    lags = np.concatenate([np.arange(width), np.arange(-width, 0)])
    return power[:, lags % variance.shape[1]] / power[0, 0]


def main() -> None:
    print(f"{'n':>6} {'width':>6} {'full ms':>9} {'columns ms':>11} {'ratio':>7} "
          f"{'max diff':>9} {'limit ms':>9} {'leak test ms':>13}")  # fmt: skip
    geometry = Geometry(0.2, 0.04, 0.7)
    for n in (256, 1024, 2048):
        sampling = Sampling.from_pupil_pixel(n, 633e-9, 5.0, 0.01 * 256 / n)
        retriever = Retriever(geometry, sampling, "deconvolve")
        check = retriever.fringe_check
        width = check.pairs[0].shape[1] // 2
        variance = np.random.default_rng(0).gamma(0.2, size=(n, n))
        full = median_ms(partial(full_transform, variance, width), 9, warmup=1)
        columns = median_ms(partial(noise_correlation, variance, width), 9, warmup=1)
        difference = np.abs(full_transform(variance, width) - noise_correlation(variance, width))
        limit = median_ms(partial(check.limit, variance), 9, warmup=1)
        spectrum, _ = retriever.spectrum(variance)
        leakage = partial(truncation_leakage, spectrum, retriever.source, check.rows, variance)
        leak = median_ms(leakage, 9, warmup=1)
        print(f"{n:>6} {width:>6} {full:>9.2f} {columns:>11.2f} {full / columns:>7.1f} "
              f"{difference.max():>9.1e} {limit:>9.2f} {leak:>13.2f}")  # fmt: skip


if __name__ == "__main__":
    script_parser(__doc__).parse_args()  # no arguments; --help: the docstring
    main()
