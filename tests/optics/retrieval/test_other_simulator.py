"""Frames made by another simulator, HCIPy (optional extra ``hcipy``): retrieved as ours.

HCIPy draws the two-arm pupil on its own grid (2 mm samples, not the retrieval's 3.9 mm, its
apertures supersampled 4x) and propagates it by its own matrix Fourier transform
(``FraunhoferPropagator``) onto a 1024-pixel detector, a finite field of view: none of the
retriever's discretisation is in the frame.  The one convention to carry over is the optical
axis: ``make_focal_grid`` puts the origin on pixel ``n // 2`` (our default CRPIX ``n/2 + 1``),
an even-sized ``make_uniform_grid`` puts it between the two central pixels, 0-based
``(n - 1) / 2`` (CRPIX ``n/2 + 0.5``), which must be given.  The set-up is issue 14's
(``tiwfs simulate``'s default geometry and Zernike mix), errors as in
:mod:`test_deconvolution_instrument`.
"""

import warnings

import numpy as np
import pytest
from instrument_frames import TERMS, full_and_inner, zernike_opd

from tiwfs.optics.pupil.sampling import Geometry, Sampling
from tiwfs.optics.retrieval.retriever import Retriever

hcipy = pytest.importorskip("hcipy")

WAVELENGTH, FOCAL = 1e-6, 10.0
RADIUS, REF_RADIUS, BASELINE = 0.25, 0.025, 1.0
STEP = 0.002  # HCIPy's pupil sample (m), unrelated to the retrieval's pupil pixel
Q, AIRY_RINGS = 8, 64  # 8 pixels per lambda F / D over +-64 lambda F / D: 1024 pixels
N = 2 * Q * AIRY_RINGS
PITCH = WAVELENGTH * FOCAL / (2 * RADIUS) / Q
opd = zernike_opd(TERMS, WAVELENGTH, RADIUS)


def hcipy_frame(focal_grid) -> np.ndarray:
    """HCIPy's noiseless frame of the main disk (WFE :func:`opd`) and a flat reference disk at
    ``+B`` along x; the pair is centred on HCIPy's grid (a common shift changes no intensity)."""
    main_x = -BASELINE / 2
    shape = [
        int(np.ceil((BASELINE + 2 * RADIUS + 0.02) / STEP / 2)) * 2,
        int(np.ceil((2 * RADIUS + 0.02) / STEP / 2)) * 2,
    ]
    grid = hcipy.make_pupil_grid(shape, [shape[0] * STEP, shape[1] * STEP])
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # HCIPy's deprecation notes on its aperture helpers
        main = hcipy.evaluate_supersampled(
            hcipy.circular_aperture(2 * RADIUS, center=[main_x, 0]), grid, 4
        )
        reference = hcipy.evaluate_supersampled(
            hcipy.circular_aperture(2 * REF_RADIUS, center=[main_x + BASELINE, 0]), grid, 4
        )
    x, y = (hcipy.Field(c, grid).shaped for c in (grid.x, grid.y))
    phase = 2 * np.pi / WAVELENGTH * opd(x - main_x, y).ravel() * (main > 0)
    field = hcipy.Field(main * np.exp(1j * phase) + reference, grid)
    propagator = hcipy.FraunhoferPropagator(grid, focal_grid, focal_length=FOCAL)
    image = propagator(hcipy.Wavefront(field, WAVELENGTH)).power.shaped
    return np.asarray(image, dtype=np.float64)


def errors(frame, method, axis):
    retriever = Retriever(
        Geometry(RADIUS, REF_RADIUS, BASELINE),
        Sampling(N, WAVELENGTH, FOCAL, PITCH),
        method,
        optical_axis=axis,
    )
    return full_and_inner(retriever.retrieve(frame), opd, RADIUS, REF_RADIUS, WAVELENGTH)


@pytest.fixture(scope="module")
def focal_grid_frame():
    return hcipy_frame(hcipy.make_focal_grid(Q, AIRY_RINGS, spatial_resolution=PITCH * Q))


def test_hcipy_focal_grid_has_its_origin_on_our_default_axis():
    # The conventions the frame's header must state: the pixel scale and the axis pixel.
    grid = hcipy.make_focal_grid(Q, AIRY_RINGS, spatial_resolution=PITCH * Q)
    x = grid.x.reshape(N, N)[0]
    assert x[1] - x[0] == pytest.approx(PITCH)
    assert x[N // 2] == pytest.approx(0.0, abs=1e-18)
    even = hcipy.make_uniform_grid([N, N], [N * PITCH, N * PITCH]).x.reshape(N, N)[0]
    assert (even[N // 2 - 1] + even[N // 2]) / 2 == pytest.approx(0.0, abs=1e-18)


@pytest.mark.parametrize("method", ["plain", "deconvolve"])
def test_hcipy_frames_are_retrieved_like_ours(focal_grid_frame, method):
    full, inner = errors(focal_grid_frame, method, None)
    # Plain: the first-order rim error of eq. 17 (about lambda/50 over the pupil, lambda/250
    # inside R - r, as on our frames); the deconvolution: the lambda/300 and never
    # worse than plain inside R - r.
    if method == "plain":
        assert full < 1 / 40 and inner < 1 / 200
    else:
        assert full < 1 / 300 and inner < 0.0039


def test_an_even_uniform_grid_needs_its_axis_between_pixels():
    frame = hcipy_frame(hcipy.make_uniform_grid([N, N], [N * PITCH, N * PITCH]))
    between = ((N - 1) / 2, (N - 1) / 2)
    full, inner = errors(frame, "deconvolve", between)
    assert full < 1 / 300 and inner < 0.0039
    # The default axis, half a pixel off, reads as a WFE tilt of half a wave across n pupil
    # pixels along each axis (conventions.md), 0.06 wave PTV across D here.
    wrong_full, _ = errors(frame, "plain", None)
    assert wrong_full > 1.4 * errors(frame, "plain", between)[0]
