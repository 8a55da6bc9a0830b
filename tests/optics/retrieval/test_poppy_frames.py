"""Cross-validation on POPPY's frames (issue 22): a second simulator, independent of HCIPy
and of ours, on a geometry neither test file uses elsewhere.

The frames (``tests/poppy_frames.py``): POPPY's apertures (its own grey edge pixels), its
Zernike optic and its matrix Fourier transform; R = 0.35 m, r = 0.04 m, B = 1.3 m,
lambda = 1.2 um, a 512-pixel detector whose field of view is 1.15 times the OTF's diameter,
Zernike Noll 4 = -0.06, 7 = 0.05, 11 = 0.03 waves.  Bounds: issue 22's acceptance (at most
lambda/300 over the support and 0.003 waves inside R - r, no fallback, noiseless below
plain).  Measured values are in the comments (benchmarks/bench_geometry_study.py prints a
table over more geometries).
"""

import warnings
from dataclasses import replace

import numpy as np
import pytest

pytest.importorskip("poppy")
pytest.importorskip("hcipy")  # the analytic truth is HCIPy's Zernike functions

import hcipy_frames  # noqa: E402
import poppy_frames  # noqa: E402
from hcipy_frames import HcipySetup, retriever, scaled_setup  # noqa: E402

SETUP = scaled_setup(0.35, 0.04, 1.3, 1.2e-6, 1.15, terms={4: -0.06, 7: 0.05, 11: 0.03})


def test_poppys_zernike_wfe_is_hcipys():
    # Two implementations of Noll's normalised Zernike terms agree on POPPY's grid: the
    # truth the errors are measured against is not POPPY's own.
    setup = SETUP
    x, y = poppy_frames.coordinates(setup)
    theirs, truth = poppy_frames.opd(setup), setup.opd(x, y)
    inside = theirs != 0
    assert inside.sum() > 10000
    assert np.abs(theirs - truth)[inside].max() < 1e-6 * np.abs(truth).max()


def test_poppys_frame_is_hcipys_within_their_edge_sampling():
    # The same instrument drawn by both (HCIPy supersampled 4x, POPPY's grey pixels): the
    # frames agree to 1e-4 of the peak (measured 6e-5), mirrored as POPPY's transform sign
    # requires (poppy_frames.frame).
    setup = HcipySetup(n=256, pitch=4 * HcipySetup.pitch)
    ours, theirs = hcipy_frames.frame(setup), poppy_frames.frame(setup)
    difference = np.abs(ours / ours.sum() - theirs / theirs.sum()).max()
    assert difference < 1e-4 * (ours / ours.sum()).max()


def _errors(setup, method):
    frame = poppy_frames.frame(setup)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        result = retriever(setup, method).retrieve(frame)
    return hcipy_frames.errors(result, setup), result


# Measured (plain full / inner; deconvolved full / inner): circular 0.0082 / 0.0034,
# 0.0015 / 0.0011; obscured + 4 spiders 0.0090 / 0.0033, 0.0017 / 0.0013.
@pytest.mark.parametrize("aperture", ["circular", "obscured"])
def test_noiseless_poppy_frames_meet_the_acceptance_and_beat_plain(aperture):
    setup = replace(SETUP, aperture=aperture)
    (full, inner), result = _errors(setup, "deconvolve")
    (plain_full, plain_inner), _ = _errors(setup, "plain")
    assert not result.fell_back
    assert full <= 1 / 300 and inner <= 0.003
    assert full < plain_full and inner < plain_inner
