"""One short test per convention, in the spirit of POPPY's test_sign_conventions.

Each test states the convention, builds the smallest case that shows it, and checks it
against a hand-derivable truth (symmetry, the Fourier shift theorem, eq. 13 of Henault 2005).

* SI units; arrays indexed [y, x]; pupil origin on index n // 2;
* reference pupil centred at B (cos th, sin th);
* a WFE Delta multiplies the field by exp(+i 2 pi Delta / lambda);
* focal field = sum a exp[-i 2 pi (u x + v y)], u = x' / (lambda F): a WFE slope s (m/m)
  moves the PSF by +F s on the detector;
* optical axis on detector index n // 2 unless a 0-based (y, x) is given; Frame's CRPIX is
  1-based FITS (CRPIX1 = x index + 1);
* OTF = inverse FT of the PSF, 1 at the origin, pixel lambda F / (n p) in pupil coordinates;
  the lobe at -B carries +Delta, the lobe at +B its 180-degree-rotated conjugate;
* sum(psf) = sum(|pupil field|^2); positive defocus (edge lagging) is retrieved positive.
"""

import math

import numpy as np
import pytest

from tiwfs.optics.io.frame import Frame
from tiwfs.optics.propagation.fourier import FocalPropagator
from tiwfs.optics.propagation.imaging import psf
from tiwfs.optics.propagation.two_arm import two_arm_pupil
from tiwfs.optics.pupil.apertures import CircularPupil, transmission
from tiwfs.optics.pupil.sampling import Geometry, Sampling
from tiwfs.optics.pupil.zernike import fit
from tiwfs.optics.retrieval.retriever import Retriever

N = 256
LAM = 1.0e-6
FOCAL = 20.0
PIX = 0.01
SAMPLING = Sampling.from_pupil_pixel(N, LAM, FOCAL, PIX)
R, r, B = 20.3 * PIX, 1.7 * PIX, 72.0 * PIX  # B a whole number of pixels: symmetric disks
GEOM = Geometry(R, r, B)
C = N // 2


def centroid(a):
    """(y, x) index centroid of a non-negative array."""
    iy, ix = np.indices(a.shape)
    return (a * iy).sum() / a.sum(), (a * ix).sum() / a.sum()


def otf(image):
    """Inverse FT of a PSF with the optical axis on index n // 2, lag 0 on index n // 2."""
    o = np.fft.fftshift(np.fft.ifft2(np.fft.ifftshift(image)))
    return o / o[C, C]


def test_arrays_are_indexed_y_then_x():
    # A WFE that depends on x only varies along axis 1; a baseline along +y moves the
    # reference pupil along axis 0.
    geometry = Geometry(R, r, B, math.pi / 2)
    pupil = two_arm_pupil(N, PIX, geometry, main_opd=lambda x, y: 1e-7 * x / R + 0 * y)
    inside = pupil.main.amplitude > 0
    opd = np.where(inside, pupil.main.opd, np.nan)
    assert np.nanstd(opd[:, C]) == 0  # constant down a column
    assert np.nanstd(opd[C, :]) > 0  # varies along a row
    cy, cx = centroid(pupil.reference.amplitude)
    assert (cy, cx) == pytest.approx((C + B / PIX, C), abs=1e-9)


def test_pupil_origin_is_index_n_over_2():
    pupil = two_arm_pupil(N, PIX, GEOM)
    x, y = pupil.coordinates()
    assert x[0, C] == 0 and y[C, 0] == 0
    assert SAMPLING.pupil_coordinates()[C] == 0
    assert centroid(pupil.main.amplitude) == pytest.approx((C, C), abs=1e-9)


def test_reference_centre_is_b_cos_sin():
    th = math.radians(30)
    geometry = Geometry(R, 4.7 * PIX, 70.3 * PIX, th)  # a wider disk: a finer centroid
    ref = two_arm_pupil(N, PIX, geometry, oversample=8).reference.amplitude
    cy, cx = centroid(ref)
    assert cx == pytest.approx(C + 70.3 * math.cos(th), abs=2e-2)
    assert cy == pytest.approx(C + 70.3 * math.sin(th), abs=2e-2)


def test_wfe_multiplies_the_field_by_exp_plus_i():
    delta = 0.1 * LAM  # a 0.1-wave piston on the main arm
    pupil = two_arm_pupil(N, PIX, GEOM, main_opd=lambda x, y: delta + 0 * x)
    field = pupil.field(LAM)
    assert np.angle(field[C, C]) == pytest.approx(+2 * np.pi * 0.1)
    assert np.angle(field[C, C + round(B / PIX)]) == 0  # the reference is untouched


def test_wfe_slope_moves_the_psf_towards_plus_x_prime():
    # exp(+i 2 pi s x / lambda) exp(-i 2 pi u x) peaks at u = s / lambda: x' = F s.
    x = (np.arange(N) - C) * PIX
    disk = transmission(CircularPupil(R), x[None, :], x[:, None], PIX)
    prop = FocalPropagator((N, N), PIX, LAM, FOCAL, (N, N), SAMPLING.pixel_pitch)
    s = 2 * SAMPLING.pixel_pitch / FOCAL  # two detector pixels
    flat = prop.intensity(disk)
    along_x = prop.intensity(disk * np.exp(2j * np.pi * s * x[None, :] / LAM))
    along_y = prop.intensity(disk * np.exp(2j * np.pi * s * x[:, None] / LAM))
    assert np.unravel_index(flat.argmax(), flat.shape) == (C, C)
    assert np.unravel_index(along_x.argmax(), flat.shape) == (C, C + 2)
    assert np.unravel_index(along_y.argmax(), flat.shape) == (C + 2, C)


def test_focal_field_of_a_centred_point_is_flat():
    # eq. 2: a point source on the pupil origin radiates exp(-i 2 pi u * 0) = 1 everywhere.
    n = 64
    a = np.zeros((n, n))
    a[n // 2, n // 2] = 1.0
    pitch = LAM * FOCAL / (n * PIX)
    fft = FocalPropagator((n, n), PIX, LAM, FOCAL, (n, n), pitch, dtype=np.complex128)
    assert fft.uses_fft
    np.testing.assert_allclose(fft.field(a), np.ones((n, n)), atol=1e-12)


def test_mft_focal_field_follows_eq_2():
    # The MFT path (a detector window) gives exp(-i 2 pi u x0) for a point at x0.
    n, x0 = 64, 3
    a = np.zeros((n, n))
    a[n // 2, n // 2 + x0] = 1.0
    pitch = LAM * FOCAL / (n * PIX)
    mft = FocalPropagator((n, n), PIX, LAM, FOCAL, (16, 16), pitch, dtype=np.complex128)
    assert not mft.uses_fft
    k = np.arange(16) - 8  # detector pixels from the optical axis: u x0 = k x0 / n
    expected = np.broadcast_to(np.exp(-2j * np.pi * k * x0 / n)[None, :], (16, 16))
    np.testing.assert_allclose(mft.field(a), expected, atol=1e-12)


def test_optical_axis_default_and_given():
    pupil = two_arm_pupil(N, PIX, GEOM)
    centred = psf(pupil, SAMPLING)
    assert np.unravel_index(centred.argmax(), centred.shape) == (C, C)
    moved = psf(pupil, SAMPLING, optical_axis=(C - 10, C + 4))  # 0-based (y, x)
    assert np.unravel_index(moved.argmax(), moved.shape) == (C - 10, C + 4)


def test_frame_crpix_is_one_based_x_then_y():
    data = np.ones((N, N))
    assert Frame(data, LAM, FOCAL, SAMPLING.pixel_pitch, GEOM).crpix == (C + 1, C + 1)
    assert Frame(data, LAM, FOCAL, SAMPLING.pixel_pitch, GEOM).optical_axis == (C, C)
    frame = Frame(data, LAM, FOCAL, SAMPLING.pixel_pitch, GEOM, crpix=(101.5, 31.25))
    assert frame.optical_axis == (30.25, 100.5)  # (y, x), 0-based
    assert Retriever.for_frame(frame).optical_axis == (30.25, 100.5)


def test_otf_pixel_is_lambda_f_over_n_p():
    # A disk's OTF is cut off at 2R: 2R / (lambda F / (n p)) lags from the origin.
    x = (np.arange(N) - C) * PIX
    disk = transmission(CircularPupil(R), x[None, :], x[:, None], PIX)
    prop = FocalPropagator(
        (N, N), PIX, LAM, FOCAL, (N, N), SAMPLING.pixel_pitch, dtype=np.complex128
    )
    row = np.abs(otf(prop.intensity(disk))[C])
    cutoff = 2 * R / SAMPLING.pupil_pixel  # 40.6 lags
    lags = np.abs(np.arange(N) - C)
    assert row[C] == pytest.approx(1.0)
    assert row[lags <= cutoff - 1].min() > 1e-4
    assert row[lags > cutoff + 1].max() < 1e-9


def test_lobe_at_minus_b_carries_plus_delta():
    # eq. 13: C_P(x - B) ~ B_R exp(+i 2 pi Delta / lambda) around lag -B; the +B lobe is
    # its conjugate rotated by 180 degrees.  A tilt Delta = s x shows the sign directly.
    s = 0.02 * LAM / PIX  # 0.02 wave per pupil pixel
    pupil = two_arm_pupil(N, PIX, GEOM, main_opd=lambda x, y: s * x + 0 * y)
    o = otf(psf(pupil, SAMPLING))
    b, d = round(B / PIX), 10  # look 10 pixels to the +x side of the lobe centre
    minus_b = np.angle(o[C, C - b + d] * np.conj(o[C, C - b]))
    plus_b = np.angle(o[C, C + b - d] * np.conj(o[C, C + b]))
    assert minus_b == pytest.approx(+2 * np.pi * s * d * PIX / LAM, abs=1e-4)
    assert plus_b == pytest.approx(-2 * np.pi * s * d * PIX / LAM, abs=1e-4)
    np.testing.assert_allclose(o[::-1, ::-1][:-1, :-1], np.conj(o)[1:, 1:], atol=1e-6)
    # And the retriever reads the -B lobe: the same slope comes back with its sign.
    result = Retriever(GEOM, SAMPLING).retrieve(psf(pupil, SAMPLING))
    inner = result.mask & (result.x[None, :] ** 2 + result.y[:, None] ** 2 <= (R - 2 * r) ** 2)
    xs = np.broadcast_to(result.x[None, :], inner.shape)[inner]
    assert np.polyfit(xs, result.wfe[inner], 1)[0] == pytest.approx(s, rel=1e-3)


def test_positive_defocus_is_retrieved_positive():
    # WFE = +a rho^2 (the edge behind the centre) -> positive Noll Z4.
    a = 0.2 * LAM
    pupil = two_arm_pupil(N, PIX, GEOM, main_opd=lambda x, y: a * (x**2 + y**2) / R**2)
    result = Retriever(GEOM, SAMPLING).retrieve(psf(pupil, SAMPLING))
    x, y = result.x[None, :], result.y[:, None]
    inner = result.mask & (x**2 + y**2 <= (R - 2 * r) ** 2)
    z4 = fit(result.wfe, inner, x, y, R, [1, 4])[1]
    assert z4 == pytest.approx(a / (2 * math.sqrt(3)), rel=2e-2)


def test_psf_sums_to_the_pupil_energy():
    pupil = two_arm_pupil(N, PIX, GEOM, amplitude_ratio=0.6, oversample=4)
    energy = (np.abs(pupil.field(LAM)) ** 2).sum()
    assert psf(pupil, SAMPLING).sum(dtype=np.float64) == pytest.approx(energy, rel=1e-5)
