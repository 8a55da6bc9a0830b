r"""Detector model: a noiseless PSF and a photon count in, a quantised frame in ADU out.

Per-pixel model
---------------
For pixel ``k`` of a frame whose noiseless image is normalised to ``i_k`` (``sum i_k = 1``),
an exposure that brings ``N_ph`` photons to the detector gives, in order:

1. photon expectation ``phi_k = N_ph i_k``;
2. pixel integration: ``phi_k`` convolved with the box pixel, i.e. its discrete Fourier
   transform multiplied by ``sinc(f_x) sinc(f_y)`` (numpy ``sinc``, ``f`` in cycles/pixel).
   For a band-limited (Nyquist-sampled) image this is *exactly* the integral of the
   continuous intensity over each 100 %-fill-factor square pixel, and it keeps the total flux;
3. expected charge ``mu_k = eta phi_k + D t`` (QE ``eta``, dark current ``D``, exposure ``t``);
   applying the QE to the expectation is exact, since a binomially thinned Poisson variable is
   Poisson;
4. collected charge ``q_k ~ Poisson(mu_k)``, then ``e_k = q_k + n_k`` with read noise
   ``n_k ~ N(0, sigma_r^2)``, all independent between pixels: ``E[e_k] = mu_k`` and
   ``Var[e_k] = mu_k + sigma_r^2``;
5. full well: ``e_k > W`` is flagged saturated and held at ``W``;
6. nonlinearity ``m_k = e_k (1 + c_2 e_k + c_3 e_k^2 + ...)``;
7. ``a_k = m_k / g + b`` ADU (gain ``g`` in e-/ADU, bias ``b``), rounded to an integer and
   clipped to ``[0, 2^bits - 1]``; the top code is flagged saturated, the bottom one as
   underflow.  Rounding adds a variance ``g^2 / 12`` e-^2.

Steps 5 and 6 are written in this order (clip the charge, then apply the polynomial) so that
the polynomial is never evaluated beyond the full well, where a compressive curve may turn
over; since the polynomial is checked to be increasing on ``[0, W]`` this is the same as
clipping the nonlinear signal at ``m(W)``.

SNR of the crossed lobe under photon noise
------------------------------------------
The retrieval (eqs. 11-17) takes the inverse DFT of the frame.  Write it unnormalised,
``C(f) = sum_k e_k exp(+2 i pi f.k / n)``.  Its mean is ``N_e C_P(f)`` with ``N_e = sum mu_k``
the total charge and ``C_P`` the OTF normalised to 1 at the origin (eq. 13).  Because the pixel
noises are independent, the noise of ``C(f)`` is *white*: ``E|dC(f)|^2 = sum_k Var[e_k]
= N_e + n_pix sigma_r^2``, the same at every frequency, split equally between the two
quadratures (``f != 0``).  Inside the crossed lobe, away from the pupil rim,
``|C_P| ~ C_A C / (1 + C_A^2 C)`` (eq. 13 with ``|B_R e^{i phi} (x) B_r / pi r^2| ~ 1``), so per
OTF sample, photon noise only,::

    SNR = |signal| / sqrt(noise) = C_A C sqrt(N_e) / (1 + C_A^2 C)
    sigma_phase = 1 / (sqrt(2) SNR)        (radians; WFE error = lambda sigma_phase / (2 pi))

With ``N_e = eta n_A pi R^2 (1 + C_A^2 C)`` (``n_A`` photons per unit area of the main pupil)
this is ``SNR = C_A pi r^2 sqrt(eta n_A / (pi R^2 (1 + C_A^2 C)))``: proportional to
``S C_A`` (``S = pi r^2``), as stated in section 4 of Henault 2005.  Read noise and dark current
add ``n_pix (sigma_r^2 + D t)`` to the noise; the pixel MTF multiplies the lobe signal (not the
noise) by ``sinc(f_x p) sinc(f_y p)``.  A derivation, with the lobe's sample count and
correlation, belongs to a later document.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np
import scipy.fft
from numpy.polynomial import polynomial as P

from tiwfs.optics.io.frame import check_finite_image

#: Largest ADC depth: float32 holds every integer up to 2**24 exactly.
MAX_ADC_BITS = 24


def as_generator(rng: np.random.Generator | int) -> np.random.Generator:
    """A ``numpy.random.Generator`` from a Generator (returned as is) or an int seed.

    ``None`` is refused on purpose: every simulated frame must be reproducible.
    """
    if isinstance(rng, np.random.Generator):
        return rng
    if isinstance(rng, (int, np.integer)) and not isinstance(rng, bool):
        return np.random.default_rng(int(rng))
    raise TypeError(f"rng must be a numpy.random.Generator or an int seed, got {rng!r}")


def apply_pixel_mtf(image: np.ndarray) -> np.ndarray:
    """Integrate a sampled, band-limited intensity over square box pixels.

    Multiplies the frame's DFT by ``sinc(f_x) sinc(f_y)`` (``f`` in cycles per pixel, numpy
    ``sinc(x) = sin(pi x) / (pi x)``).  The DC term is untouched, so the sum is conserved.

    Parameters
    ----------
    image : ndarray, shape (ny, nx)
        Intensity sampled at the pixel centres, indexed ``[y, x]``.

    Returns
    -------
    ndarray
        The pixel-integrated image (float64, same shape).  Values may dip slightly below 0
        where the input is not band-limited (ringing).
    """
    image = np.asarray(image, dtype=float)
    ny, nx = image.shape
    mtf = np.sinc(np.fft.fftfreq(ny))[:, None] * np.sinc(np.fft.rfftfreq(nx))[None, :]
    return scipy.fft.irfft2(scipy.fft.rfft2(image) * mtf, s=(ny, nx))


@dataclass(frozen=True, eq=False)
class Exposure:
    """One simulated detector read-out.

    Parameters
    ----------
    data : ndarray of float32
        The frame in ADU, indexed ``[y, x]`` (integers when the detector has an ADC).
    saturated : ndarray of bool
        Pixels whose charge passed the full well, or whose ADU hit the ADC top code; their
        values are clipped and must not be trusted.
    electrons_expected : ndarray of float64
        Expected linear charge ``mu = QE * photons + dark * exposure`` (e-), before noise.
    underflow : ndarray of bool
        Pixels clipped at ADC code 0 (a bias too low for the read noise biases faint pixels).
    """

    data: np.ndarray
    saturated: np.ndarray
    electrons_expected: np.ndarray
    underflow: np.ndarray

    def __post_init__(self) -> None:
        # Frozen dataclass: make the arrays read-only too, so nobody edits a frame in place.
        for name in ("data", "saturated", "electrons_expected", "underflow"):
            getattr(self, name).flags.writeable = False

    @property
    def any_saturated(self) -> bool:
        """True if at least one pixel is saturated."""
        return bool(self.saturated.any())


def _check_range(name: str, value: float, low: float, high: float, closed_low: bool) -> None:
    ok_low = value >= low if closed_low else value > low
    if not (ok_low and value <= high and not math.isnan(value)):
        bracket = "[" if closed_low else "("
        raise ValueError(f"{name} must lie in {bracket}{low:g}, {high:g}], got {value!r}")


@dataclass(frozen=True)
class Detector:
    """A CCD/CMOS-like detector.

    Parameters
    ----------
    quantum_efficiency : float
        Fraction of photons converted to electrons, in ``(0, 1]``.
    read_noise : float
        Gaussian read noise, e- RMS per pixel (>= 0).
    dark_current : float
        e- per second per pixel (>= 0).
    exposure : float
        Integration time, seconds (> 0).  It only sets the dark charge: the ``photons`` given
        to :meth:`expose` already are the count for this exposure
        (:func:`tiwfs.optics.propagation.source.photons_per_frame`).
    full_well : float
        Pixel capacity in e- (> 0; ``inf`` for none).
    gain : float
        e- per ADU (> 0).
    adc_bits : int or None
        ADC depth, 1 to 24 bits; ``None`` keeps the continuous signal (no rounding, no clip).
    bias : float
        Offset added to every pixel, ADU (>= 0, at most the ADC top code).
    nonlinearity : tuple of float
        ``(c2, c3, ...)`` such that the measured charge is
        ``e (1 + c2 e + c3 e^2 + ...) = e + c2 e^2 + c3 e^3 + ...`` (e- units; e.g. a
        compression of 1 % at 1e5 e- is ``c2 = -1e-7``).  It must be increasing on
        ``[0, full_well]`` so that :meth:`to_electrons` can invert it.  Empty: linear.
    pixel_mtf : bool
        Integrate the image over the pixel boxes (:func:`apply_pixel_mtf`).
    shot_noise : bool
        Draw Poisson photon and dark noise; ``False`` keeps the expected charge (for tests that
        isolate the other terms).
    """

    quantum_efficiency: float
    read_noise: float
    dark_current: float
    exposure: float
    full_well: float
    gain: float
    adc_bits: int | None
    bias: float = 0.0
    nonlinearity: tuple[float, ...] = ()
    pixel_mtf: bool = True
    shot_noise: bool = True

    def __post_init__(self) -> None:
        _check_range("quantum_efficiency", self.quantum_efficiency, 0.0, 1.0, closed_low=False)
        for name in ("read_noise", "dark_current"):
            _check_range(name, getattr(self, name), 0.0, math.inf, closed_low=True)
            if not math.isfinite(getattr(self, name)):
                raise ValueError(f"{name} must be finite, got {getattr(self, name)!r}")
        for name in ("exposure", "gain"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0):
                raise ValueError(f"{name} must be a finite positive number, got {value!r}")
        _check_range("full_well", self.full_well, 0.0, math.inf, closed_low=False)
        if self.adc_bits is not None:
            bits = self.adc_bits
            if not isinstance(bits, (int, np.integer)) or isinstance(bits, bool):
                raise ValueError(f"adc_bits must be an int or None, got {bits!r}")
            _check_range("adc_bits", bits, 1, MAX_ADC_BITS, closed_low=True)
        top = self.adc_top if self.adc_bits is not None else math.inf
        if not math.isfinite(self.bias):
            raise ValueError(f"bias must be finite, got {self.bias!r}")
        _check_range("bias", self.bias, 0.0, top, closed_low=True)
        coefficients = tuple(float(c) for c in self.nonlinearity)
        if not all(math.isfinite(c) for c in coefficients):
            raise ValueError(f"nonlinearity coefficients must be finite, got {self.nonlinearity}")
        object.__setattr__(self, "nonlinearity", coefficients)
        if coefficients:
            self._check_monotonic()
        for name in ("pixel_mtf", "shot_noise"):
            if not isinstance(getattr(self, name), (bool, np.bool_)):
                raise ValueError(f"{name} must be a bool, got {getattr(self, name)!r}")

    @classmethod
    def ideal(cls, exposure: float = 1.0, **changes) -> Detector:
        """A noiseless, perfect detector: QE 1, no read noise, no dark, no full well, unit
        gain, no ADC, no nonlinearity, no pixel MTF, no shot noise.

        ``changes`` switch single terms back on, e.g. ``Detector.ideal(shot_noise=True)``.
        """
        base = cls(
            quantum_efficiency=1.0,
            read_noise=0.0,
            dark_current=0.0,
            exposure=exposure,
            full_well=math.inf,
            gain=1.0,
            adc_bits=None,
            pixel_mtf=False,
            shot_noise=False,
        )
        return replace(base, **changes)

    @property
    def adc_top(self) -> int:
        """Largest ADC code ``2^bits - 1`` (raises if the detector has no ADC)."""
        if self.adc_bits is None:
            raise ValueError("this detector has no ADC (adc_bits is None)")
        return 2 ** int(self.adc_bits) - 1

    # --- nonlinearity -------------------------------------------------------------------
    @property
    def _poly(self) -> np.ndarray:
        """Power-series coefficients of ``m(e) = e + c2 e^2 + ...`` (lowest order first)."""
        return np.array((0.0, 1.0, *self.nonlinearity))

    def _check_monotonic(self) -> None:
        # m'(0) = 1 > 0, so m' > 0 on [0, W] unless m' has a real root there.
        roots = P.polyroots(P.polyder(self._poly))
        real = roots[np.abs(roots.imag) <= 1e-9 * np.maximum(1.0, np.abs(roots))].real
        bad = real[(real >= 0) & (real <= self.full_well)]
        if bad.size:
            raise ValueError(
                f"nonlinearity {self.nonlinearity} turns over at e = {bad.min():.6g} e-, "
                f"inside [0, full_well = {self.full_well:g}]: it must be increasing there to "
                "be invertible"
            )

    def apply_nonlinearity(self, electrons: np.ndarray) -> np.ndarray:
        """Measured charge ``e (1 + c2 e + c3 e^2 + ...)`` of linear charge ``electrons``."""
        electrons = np.asarray(electrons, dtype=float)
        if not self.nonlinearity:
            return electrons
        return P.polyval(electrons, self._poly)

    def linearise(
        self, measured: np.ndarray, tol: float = 1e-13, max_iter: int = 100
    ) -> np.ndarray:
        """Invert :meth:`apply_nonlinearity` by vectorised Newton iterations.

        Values above the measured full-well level ``m(W)`` map to ``W`` (they are saturated
        anyway).  Starting from ``e = measured``, Newton converges monotonically for a convex
        or concave ``m`` (one coefficient, either sign) that increases on ``[0, W]``; a
        failure to converge raises ``RuntimeError`` rather than returning a wrong charge.
        """
        measured = np.asarray(measured, dtype=float)
        if not self.nonlinearity:
            return measured
        poly, dpoly = self._poly, P.polyder(self._poly)
        if math.isfinite(self.full_well):
            measured = np.minimum(measured, P.polyval(self.full_well, poly))
        e = measured.copy()
        for _ in range(max_iter):
            step = (P.polyval(e, poly) - measured) / P.polyval(e, dpoly)
            e -= step
            if np.all(np.abs(step) <= tol * np.maximum(1.0, np.abs(e))):
                return e
        worst = np.unravel_index(np.argmax(np.abs(step)), step.shape) if step.ndim else ()
        raise RuntimeError(
            f"nonlinearity inversion did not converge in {max_iter} iterations "
            f"(worst pixel {tuple(int(i) for i in worst)}, last step {np.max(np.abs(step)):g} e-)"
        )

    # --- the exposure -------------------------------------------------------------------
    def expected_electrons(self, image: np.ndarray, photons: float) -> np.ndarray:
        """Expected charge per pixel ``QE * photons * i_k (pixel-integrated) + dark * t``.

        Parameters
        ----------
        image : ndarray, shape (ny, nx)
            Noiseless intensity, any normalisation, >= 0 (tiny negative rounding is clipped).
        photons : float
            Expected total photon count on the frame during this exposure (>= 0).
        """
        image = np.asarray(image, dtype=float)
        check_finite_image(image, "image")
        if not (math.isfinite(photons) and photons >= 0):
            raise ValueError(f"photons must be a finite number >= 0, got {photons!r}")
        peak = float(image.max())
        if peak <= 0:
            raise ValueError(f"image must have a positive total, got max {peak!r}")
        # FFT-made PSFs carry ~1e-16 relative negatives; anything bigger is a caller's bug.
        if image.min() < -1e-9 * peak:
            iy, ix = np.unravel_index(np.argmin(image), image.shape)
            raise ValueError(
                f"image has a negative intensity {image.min():g} at [y={iy}, x={ix}] "
                f"(below -1e-9 of the peak {peak:g})"
            )
        image = np.clip(image, 0.0, None)
        phi = image * (photons / image.sum())
        if self.pixel_mtf:
            # Ringing of a non-band-limited input can go below 0; Poisson needs >= 0.
            phi = np.clip(apply_pixel_mtf(phi), 0.0, None)
        return self.quantum_efficiency * phi + self.dark_current * self.exposure

    def expose(self, image: np.ndarray, photons: float, rng: np.random.Generator | int) -> Exposure:
        """Simulate one read-out of ``image`` receiving ``photons`` photons in total.

        Parameters
        ----------
        image : ndarray, shape (ny, nx)
            Noiseless PSF (any normalisation, e.g. :func:`tiwfs.optics.propagation.imaging.psf`),
            ``[y, x]``.
        photons : float
            Expected total photon count on the frame for this exposure.
        rng : numpy.random.Generator or int
            Random source; the same seed gives the same frame.

        Returns
        -------
        Exposure
            The ADU frame (float32) with its saturation and underflow masks.
        """
        mu = self.expected_electrons(image, photons)
        rng = as_generator(rng)
        charge = rng.poisson(mu).astype(float) if self.shot_noise else mu.copy()
        if self.read_noise > 0:
            charge += rng.normal(0.0, self.read_noise, charge.shape)
        saturated = charge > self.full_well
        charge = np.minimum(charge, self.full_well)
        adu = self.apply_nonlinearity(charge) / self.gain + self.bias
        if self.adc_bits is None:
            underflow = np.zeros(adu.shape, dtype=bool)
        else:
            adu = np.rint(adu)
            saturated |= adu >= self.adc_top
            underflow = adu < 0
            adu = np.clip(adu, 0, self.adc_top)
        return Exposure(adu.astype(np.float32), saturated, mu, underflow)

    def to_electrons(self, adu: np.ndarray) -> np.ndarray:
        """Calibrated linear charge (e-) of a frame in ADU: ``(adu - bias) * gain`` linearised.

        What a calibrated pipeline does; saturated pixels come back as ``full_well`` at most
        and should be masked with :attr:`Exposure.saturated`.
        """
        measured = (np.asarray(adu, dtype=float) - self.bias) * self.gain
        return self.linearise(measured)
