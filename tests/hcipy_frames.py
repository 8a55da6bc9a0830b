"""Frames made by another simulator, HCIPy, on grids unrelated to ours (test helper).

Evaluation side only: nothing that makes a frame uses the library's apertures, propagators
or the retriever's operator (:func:`support` and :func:`retriever` build what a user would
give the retriever: the geometry, sampling, axis and the main pupil's support). HCIPy draws
the two-arm pupil on its own pupil grid (``step`` metres, unrelated to the retrieval's pupil
pixel), either binary (apertures evaluated at its sample points) or supersampled (each
sample's area fraction, ``supersample`` x ``supersample``), and propagates it by its own
matrix Fourier transform (``FraunhoferPropagator``) onto an even-sized detector grid
(``make_uniform_grid``, whose optical axis lies between the two central pixels, 0-based
``(n - 1) / 2``). Options:

- ``aperture``: ``"circular"``, ``"obscured"`` (central obscuration and four spiders,
  HCIPy's ``make_obstructed_circular_aperture``) or ``"hexagonal"`` (one ring of hexagonal
  segments around a central one, ``make_hexagonal_segmented_aperture``);
- ``band``: a fractional bandwidth, sampled by ``band_samples`` wavelengths of equal weight
  (the WFE fixed in metres);
- ``pixel_fine``: the PSF computed on a detector grid ``pixel_fine`` times finer and binned,
  so that each pixel integrates the intensity over its area (a detector's pixel response);
- ``photons`` and ``seed``: Poisson noise for a frame of that many detected photons.

:func:`errors` measures a retrieval against the analytic WFE over its support (full) and
over the support's part farther than ``r`` from its edge (inner: inside ``R - r`` for a disk,
away from the vanes and the obscuration).
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass, field

import hcipy
import numpy as np
from scipy import ndimage

from tiwfs.optics.pupil.apertures import CircularPupil, HexSegmentedPupil
from tiwfs.optics.pupil.sampling import Geometry, Sampling
from tiwfs.optics.retrieval.retriever import Retriever


@dataclass(frozen=True)
class HcipySetup:
    """One HCIPy frame's instrument: geometry, sampling, WFE and how HCIPy draws it.

    Defaults are unrelated to our simulator's: R = 0.3 m, r = 0.035 m, B = 1.13 m along x,
    lambda = 0.8 um,
    F = 12 m, pixels of 1.61 um (6.34 pixels per lambda F / D), HCIPy pupil samples of
    2.3 mm (the retrieval's pupil pixel is 5.8 mm on 1024 pixels).
    """

    n: int = 1024
    radius: float = 0.3
    ref_radius: float = 0.035
    baseline: float = 1.13
    wavelength: float = 0.8e-6
    focal_length: float = 12.0
    pitch: float = 1.61e-6
    step: float = 2.3e-3
    supersample: int = 4
    aperture: str = "circular"
    obscuration_ratio: float = 0.3
    spider_width: float = 0.012
    segment_gap: float = 0.006
    band: float = 0.0
    band_samples: int = 5
    pixel_fine: int = 1
    photons: float | None = None
    seed: int = 0
    terms: dict = field(default_factory=lambda: {4: 0.07, 6: -0.09, 8: 0.06, 12: 0.04})

    @property
    def pupil_pixel(self) -> float:
        """The retrieval's pupil pixel ``lambda F / (n p)`` (m)."""
        return self.wavelength * self.focal_length / (self.n * self.pitch)

    @property
    def optical_axis(self) -> tuple[float, float]:
        """0-based ``(y, x)`` detector position of the optical axis: between pixels."""
        return ((self.n - 1) / 2, (self.n - 1) / 2)

    @property
    def segment_flat_to_flat(self) -> float:
        """Flat-to-flat size of one segment: three segments and two gaps span 2R's width
        across flats of the one-ring pattern (the outer vertices reach about R)."""
        return (2 * self.radius * np.sqrt(3) / 2 - 2 * self.segment_gap) / 3

    def opd(self, x: np.ndarray, y: np.ndarray) -> np.ndarray:
        """The analytic WFE (m): Zernike terms (Noll, waves RMS) over the disk of radius R."""
        return zernike_sum(self.terms, x / self.radius, y / self.radius) * self.wavelength


def scaled_setup(
    radius: float,
    ref_radius: float,
    baseline: float,
    wavelength: float,
    margin: float,
    n: int = 512,
    **other,
) -> HcipySetup:
    """A setup of another geometry whose detector's field of view is ``margin`` times the
    OTF's diameter ``2 (B + R + r)`` (the pupil pixel ``2 (B + R + r) margin / n``): a margin
    near 1 samples the PSF coarsely and cuts its wings close in; ``other``: further fields."""
    pupil_pixel = 2 * (baseline + radius + ref_radius) * margin / n
    pitch = wavelength * HcipySetup.focal_length / (n * pupil_pixel)
    return HcipySetup(
        n=n,
        radius=radius,
        ref_radius=ref_radius,
        baseline=baseline,
        wavelength=wavelength,
        pitch=pitch,
        **other,
    )


def zernike_sum(terms: dict, u: np.ndarray, v: np.ndarray) -> np.ndarray:
    """Sum of Noll-normalised Zernike terms (Noll index: coefficient, RMS) at unit-disk
    coordinates ``(u, v)``, by HCIPy's own Zernike functions (not the library's)."""
    u, v = np.broadcast_arrays(np.asarray(u, dtype=float), np.asarray(v, dtype=float))
    # HCIPy's radial recursion divides by rho^2 (nan at the centre for Noll 11, 16, ...):
    # the polynomials are continuous, so the centre is read a hair beside it.
    u = np.where((u == 0) & (v == 0), 1e-9, u)
    points = hcipy.CartesianGrid(hcipy.UnstructuredCoords([u.ravel(), v.ravel()]))
    total = sum(value * np.asarray(hcipy.zernike_noll(j, 2, points)) for j, value in terms.items())
    return np.reshape(total, u.shape)


def _main_aperture(setup: HcipySetup):
    if setup.aperture == "circular":
        return hcipy.make_circular_aperture(2 * setup.radius)
    if setup.aperture == "obscured":
        return hcipy.make_obstructed_circular_aperture(
            2 * setup.radius, setup.obscuration_ratio, 4, setup.spider_width
        )
    if setup.aperture == "hexagonal":
        return hcipy.make_hexagonal_segmented_aperture(
            1, setup.segment_flat_to_flat, setup.segment_gap
        )
    raise ValueError(f"aperture must be circular, obscured or hexagonal: {setup.aperture!r}")


def frame(setup: HcipySetup) -> np.ndarray:
    """HCIPy's frame of the main pupil (WFE ``setup.opd``) at the origin and a flat reference
    disk at ``+B`` along x; the pair is centred on HCIPy's grid (a common shift changes no
    intensity)."""
    main_x = -setup.baseline / 2
    margin = 0.03
    shape = [
        int(np.ceil((setup.baseline + 2 * setup.radius + margin) / setup.step / 2)) * 2,
        int(np.ceil((2 * setup.radius + margin) / setup.step / 2)) * 2,
    ]
    grid = hcipy.make_pupil_grid(shape, [shape[0] * setup.step, shape[1] * setup.step])
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # HCIPy's deprecation notes on its aperture helpers
        main_shape = hcipy.make_shifted_aperture(_main_aperture(setup), [main_x, 0])
        reference_shape = hcipy.make_circular_aperture(
            2 * setup.ref_radius, center=[main_x + setup.baseline, 0]
        )
        if setup.supersample > 1:
            main = hcipy.evaluate_supersampled(main_shape, grid, setup.supersample)
            reference = hcipy.evaluate_supersampled(reference_shape, grid, setup.supersample)
        else:
            main, reference = main_shape(grid), reference_shape(grid)
    x, y = np.asarray(grid.x) - main_x, np.asarray(grid.y)
    opd = setup.opd(x, y) * (np.asarray(main) > 0)
    fine = setup.pixel_fine
    detector = hcipy.make_uniform_grid(
        [setup.n * fine, setup.n * fine], [setup.n * setup.pitch] * 2
    )
    propagator = hcipy.FraunhoferPropagator(grid, detector, focal_length=setup.focal_length)
    if setup.band > 0:
        offsets = np.linspace(-0.5, 0.5, setup.band_samples) * setup.band
    else:
        offsets = np.zeros(1)
    image = 0.0
    for offset in offsets:
        wavelength = setup.wavelength * (1 + offset)
        phase = 2 * np.pi / wavelength * opd
        pupil = hcipy.Field(np.asarray(main) * np.exp(1j * phase) + np.asarray(reference), grid)
        image = image + np.asarray(propagator(hcipy.Wavefront(pupil, wavelength)).power)
    return detector_readout(image.reshape(setup.n * fine, setup.n * fine), setup, fine)


def detector_readout(image: np.ndarray, setup: HcipySetup, fine: int) -> np.ndarray:
    """The detector's frame of an intensity computed ``fine`` times finer than its pixels:
    each pixel integrates its ``fine x fine`` samples, then Poisson noise of
    ``setup.photons`` (seeded by ``setup.seed``) where the setup has a photon budget."""
    if fine > 1:
        image = image.reshape(setup.n, fine, setup.n, fine).sum(axis=(1, 3))
    if setup.photons is not None:
        rng = np.random.default_rng(setup.seed)
        image = rng.poisson(image * (setup.photons / image.sum())).astype(np.float64)
    return np.asarray(image, dtype=np.float64)


def errors(result, setup: HcipySetup) -> tuple[float, float]:
    """RMS error (waves) of a retrieval against ``setup.opd`` over its support (full) and
    over the support's part farther than ``r`` from its edge (inner); the phase difference
    wrapped to one wave, piston removed over the support."""
    x, y = np.meshgrid(result.x, result.y)
    mask = result.mask
    wfe = np.nan_to_num(result.wfe)
    diff = np.angle(np.exp(2j * np.pi * (wfe - setup.opd(x, y)) / setup.wavelength))
    diff = diff / (2 * np.pi)
    diff -= diff[mask].mean()
    pixel = float(result.x[1] - result.x[0])
    inner = ndimage.distance_transform_edt(np.pad(mask, 1))[1:-1, 1:-1] * pixel > setup.ref_radius
    return float(np.std(diff[mask])), float(np.std(diff[inner & mask]))


def support(setup: HcipySetup):
    """The main support a user gives the retriever: the library's aperture that HCIPy's
    draws (checked pixel for pixel in tests/optics/retrieval/test_hcipy_frames.py)."""
    if setup.aperture == "obscured":
        return CircularPupil(
            setup.radius, setup.radius * setup.obscuration_ratio, 4, setup.spider_width
        )
    if setup.aperture == "hexagonal":
        return HexSegmentedPupil(1, setup.segment_flat_to_flat, setup.segment_gap)
    return CircularPupil(setup.radius)


def retriever(setup: HcipySetup, method: str, **settings) -> Retriever:
    """A retriever with the frame's known geometry, sampling, axis and support."""
    return Retriever(
        Geometry(setup.radius, setup.ref_radius, setup.baseline),
        Sampling(setup.n, setup.wavelength, setup.focal_length, setup.pitch),
        method,
        optical_axis=setup.optical_axis,
        support=support(setup),
        **settings,
    )
