"""The FFT path's block transforms against numpy's FFT, with and without pyFFTW."""

import threading

import numpy as np
import pytest

from tiwfs.analysis.paper.cases import CASES, build_input
from tiwfs.optics.propagation import fft_blocks
from tiwfs.optics.propagation.forward import ForwardModel
from tiwfs.optics.propagation.two_arm import two_arm_pupil


@pytest.fixture(params=["fftw", "scipy"])
def backend(request, monkeypatch):
    """Each test once with pyFFTW's estimated plans and once with scipy.fft (as where pyFFTW
    is not installed), on fresh per-thread blocks."""
    if request.param == "fftw" and fft_blocks.pyfftw is None:
        pytest.skip("pyFFTW not installed")
    if request.param == "scipy":
        monkeypatch.setattr(fft_blocks, "pyfftw", None)
    monkeypatch.setattr(fft_blocks, "_PLANS", threading.local())
    return request.param


@pytest.mark.parametrize("axis", [0, 1])
@pytest.mark.parametrize("dtype", [np.complex64, np.complex128])
def test_a_block_is_transformed_along_its_axis_and_its_input_kept(backend, dtype, axis):
    rng = np.random.default_rng(5)
    values = (rng.standard_normal((7, 48)) + 1j * rng.standard_normal((7, 48))).astype(dtype)
    block, transform = fft_blocks.fft_block((7, 48), axis, dtype)
    assert block.shape == (7, 48) and block.dtype == dtype and not block.any()
    block[...] = values
    expected = np.fft.fft(values.astype(complex), axis=axis)
    tolerance = 1e-5 if dtype == np.complex64 else 1e-12
    np.testing.assert_allclose(transform(), expected, atol=tolerance * np.abs(expected).max())
    np.testing.assert_array_equal(block, values)  # out of place: the zeros a caller wrote stay


def test_each_thread_has_its_own_block_and_keeps_it(backend):
    mine = fft_blocks.fft_block((4, 16), 1, np.complex64)[0]
    assert fft_blocks.fft_block((4, 16), 1, np.complex64)[0] is mine
    assert fft_blocks.fft_block((4, 16), 0, np.complex64)[0] is not mine  # another axis
    theirs = []
    thread = threading.Thread(
        target=lambda: theirs.append(fft_blocks.fft_block((4, 16), 1, np.complex64))
    )
    thread.start()
    thread.join()
    assert theirs[0][0] is not mine


def test_table1_case1_frame_is_the_same_by_either_backend_within_single_precision(monkeypatch):
    """pyFFTW's plans and scipy.fft's round differently: the frames agree to float32
    rounding (a few 1e-7 of the peak), with the same energy."""
    if fft_blocks.pyfftw is None:
        pytest.skip("pyFFTW not installed")
    case = CASES[0]
    sampling = case.sampling
    pupil = two_arm_pupil(
        sampling.n, case.pupil_pixel, case.geometry, main_opd=build_input(case).wfe
    ).cropped()
    frames = []
    for library in (fft_blocks.pyfftw, None):
        monkeypatch.setattr(fft_blocks, "pyfftw", library)
        monkeypatch.setattr(fft_blocks, "_PLANS", threading.local())
        frames.append(ForwardModel(sampling, workers=1).intensity(pupil))
    fftw, scipy = frames
    assert not np.array_equal(fftw, scipy)  # two libraries, really
    np.testing.assert_allclose(fftw, scipy, rtol=0, atol=1e-6 * scipy.max())
    assert fftw.sum(dtype=np.float64) == pytest.approx(scipy.sum(dtype=np.float64), rel=1e-6)
