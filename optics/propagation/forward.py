"""The forward model: detector frames of a two-arm pupil (Henault 2005, eqs. 1-10 and section 4).

One :class:`ForwardModel` holds what stays fixed from frame to frame (the detector sampling,
the spectrum, the source's extent, the detector and its photon budget, the optical axis) and
turns a two-arm pupil into frames:

- each wavelength sample ``lambda_k`` of the :class:`~tiwfs.optics.propagation.spectrum.Spectrum`
gives the
  field ``a exp(+i 2 pi OPD / lambda_k)`` (the OPDs are achromatic metres) and its own
  propagator to the common detector grid (scale ``x' = lambda_k F u``);
- each point of a :class:`~tiwfs.optics.propagation.source.UniformDisk` source adds the tilt
  ``alpha . (x, y)`` to the whole entrance pupil (both arms; small angles);
- the frame is the weighted sum of those intensities, then (optionally) the detector's
  read-out of it (:meth:`tiwfs.optics.propagation.detector.Detector.expose`);
- a phase step ``delta`` (radians, the delay line on the reference arm) adds the constant
  reference OPD ``delta lambda / (2 pi)``, ``lambda`` the frame's centre wavelength.

The propagators work on the bounding box of the pupil's support only (the fast path); a caller
that builds its arms on that box itself (the tolerance criterion traces rays on the pupil
pixels alone) passes a :class:`CroppedPupil`.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence

import numpy as np

from tiwfs.optics.io.frame import Frame
from tiwfs.optics.propagation.detector import Detector, as_generator
from tiwfs.optics.propagation.fourier import FocalPropagator
from tiwfs.optics.propagation.source import UniformDisk
from tiwfs.optics.propagation.spectrum import Spectrum
from tiwfs.optics.propagation.two_arm import CroppedPupil, Region, TwoArmPupil
from tiwfs.optics.pupil.grid import PupilGrid
from tiwfs.optics.pupil.sampling import Sampling
from tiwfs.optics.pupil.support import PupilSupport


def focal_propagator(
    grid: PupilGrid,
    region: Region,
    sampling: Sampling,
    wavelength: float,
    optical_axis: tuple[float, float] | None = None,
    workers: int = -1,
) -> FocalPropagator:
    """The propagator of fields on ``region`` of ``grid`` to the detector of ``sampling``."""
    return FocalPropagator(
        grid.shape,
        grid.pixel,
        wavelength,
        sampling.focal_length,
        (sampling.n, sampling.n),
        sampling.pixel_pitch,
        optical_axis,
        region,
        workers,
    )


class ForwardModel:
    """Frames of two-arm pupils on one detector (module docstring).

    Parameters
    ----------
    sampling : Sampling
        Detector size, pitch, focal length and centre wavelength.
    spectrum : Spectrum, optional
        Wavelength samples and weights; default monochromatic at ``sampling.wavelength``.
    source : UniformDisk, optional
        The source's angular extent; default a point on the axis.
    detector : Detector, optional
        Reads each noiseless frame out (noise, quantisation, saturation); ``None`` keeps the
        noiseless intensities.  Needs ``photons``.
    photons : float, optional
        Photons reaching the detector per frame (with ``detector``).
    optical_axis : tuple of float, optional
        0-based ``(y, x)`` detector position of the optical axis; default ``(n//2, n//2)``.
    workers : int
        Threads for ``scipy.fft`` (-1: all cores).
    """

    def __init__(
        self,
        sampling: Sampling,
        spectrum: Spectrum | None = None,
        source: UniformDisk | None = None,
        detector: Detector | None = None,
        photons: float | None = None,
        optical_axis: tuple[float, float] | None = None,
        workers: int = -1,
    ) -> None:
        if (detector is None) != (photons is None):
            raise ValueError(
                f"detector and photons go together, got detector={detector!r} and "
                f"photons={photons!r}"
            )
        self.sampling = sampling
        self.spectrum = spectrum or Spectrum.monochromatic(sampling.wavelength)
        self.source = source or UniformDisk()
        self.detector = detector
        self.photons = photons
        self.optical_axis = optical_axis
        self.workers = workers
        points, point_weights = self.source.points()
        spectral = np.asarray(self.spectrum.weights)
        total = spectral.sum()
        # (wavelength index, source tilt or None on the axis, weight of the term).
        self._terms = [
            (k, None if ax == ay == 0 else (ax, ay), share * spectral[k] / total)
            for k in range(len(self.spectrum))
            for (ax, ay), share in zip(points, point_weights, strict=True)
        ]
        # One unweighted on-axis wavelength: the propagator's image needs no sum.
        self._single = len(self._terms) == 1 and self._terms[0][1:] == (None, 1.0)
        self._propagators: dict[tuple, list[FocalPropagator]] = {}

    def propagators(self, grid: PupilGrid, region: Region) -> list[FocalPropagator]:
        """One propagator per wavelength sample for fields on ``region`` of ``grid`` (cached)."""
        key = (grid, *((s.start, s.stop, s.step) for s in region))
        if key not in self._propagators:
            self._propagators[key] = [
                focal_propagator(grid, region, self.sampling, w, self.optical_axis, self.workers)
                for w in self.spectrum.wavelengths
            ]
        return self._propagators[key]

    def intensity(self, pupil: TwoArmPupil | CroppedPupil, phase_step: float = 0.0) -> np.ndarray:
        """Noiseless detector intensity of ``pupil`` with the reference stepped by ``phase_step``.

        Normalised so that ``sum = sum(|a|^2)`` (the transmitted pupil energy) when the
        detector catches the whole field.  One wavelength and one source point give the
        propagator's single-precision image as it is; a sum of several is double precision.
        """
        cropped = pupil if isinstance(pupil, CroppedPupil) else pupil.cropped()
        if phase_step:
            cropped = cropped.stepped(phase_step * self.sampling.wavelength / (2 * np.pi))
        propagators = self.propagators(cropped.grid, cropped.region)
        wavelengths = self.spectrum.wavelengths
        # Each field in the propagator's own precision (single by default), made as such.
        if self._single:
            single = propagators[0]
            return single.intensity(cropped.field(wavelengths[0], dtype=single.dtype))
        total = np.zeros((self.sampling.n, self.sampling.n))
        for k, tilt, weight in self._terms:
            field = cropped.field(wavelengths[k], tilt, propagators[k].dtype)
            total += weight * propagators[k].intensity(field)
        return total

    def images(
        self,
        pupil: TwoArmPupil | CroppedPupil,
        phase_steps: Sequence[float] | None = None,
        rng: np.random.Generator | int | None = None,
    ) -> list[np.ndarray]:
        """One float32 image per phase step (default one, unstepped), read out if detected.

        ``rng`` (a Generator, or an int seed for the whole set) is needed with a detector.
        """
        steps = (0.0,) if phase_steps is None else phase_steps
        return self.read_out([self.intensity(pupil, step) for step in steps], rng)

    def read_out(
        self, images: Sequence[np.ndarray], rng: np.random.Generator | int | None = None
    ) -> list[np.ndarray]:
        """The float32 frames of noiseless ``images`` (:meth:`intensity`, one per phase step),
        read out in order if detected: what :meth:`images` returns for them, so that one
        noiseless image can serve several noise draws."""
        rng = self._generator(rng)
        return [self._read_out(image, rng)[0] for image in images]

    def frames(
        self,
        pupil: TwoArmPupil | Callable[[float], TwoArmPupil],
        phase_steps: Sequence[float] | None = None,
        rng: np.random.Generator | int | None = None,
        support: PupilSupport | None = None,
    ) -> list[Frame]:
        """One :class:`Frame` per phase step (default one, unstepped).

        Parameters
        ----------
        pupil : TwoArmPupil or callable
            The pupil, stepped on its reference arm by each phase step; or ``f(step)`` giving
            the pupil of each step itself (a traced layout moving its delay line).
        phase_steps : sequence of float, optional
            Reference-arm phase steps, radians.
        rng : numpy.random.Generator or int, optional
            Noise source of the whole set (needed with a detector).
        support : PupilSupport, optional
            The main pupil's support, recorded in the frames; default a clear disk.

        Returns
        -------
        list of Frame
            Float32 data (ADU with a detector, whose read-out adds the PHOTONS, GAIN, BIAS and
            NSATUR cards to ``extra``), the model's wavelength, focal length, pitch, optical
            axis and bandwidth, and the pupil's geometry.
        """
        rng = self._generator(rng)
        steps = (0.0,) if phase_steps is None else phase_steps
        support = support or PupilSupport()
        s = self.sampling
        axis = self.optical_axis
        crpix = None if axis is None else (axis[1] + 1.0, axis[0] + 1.0)
        frames = []
        for step in steps:
            arms, reference_step = (pupil(step), 0.0) if callable(pupil) else (pupil, step)
            data, extra = self._read_out(self.intensity(arms, reference_step), rng)
            frames.append(
                Frame(
                    data,
                    s.wavelength,
                    s.focal_length,
                    s.pixel_pitch,
                    arms.geometry,
                    crpix=crpix,
                    bandwidth=self.spectrum.bandwidth,
                    extra=extra,
                    support=support,
                )
            )
        return frames

    def _generator(self, rng: np.random.Generator | int | None) -> np.random.Generator | None:
        """One Generator for a whole set of frames (an int seed must not restart per frame)."""
        if self.detector is None:
            return None
        if rng is None:
            raise ValueError("a detector read-out needs rng: a numpy Generator or an int seed")
        return as_generator(rng)

    def _read_out(self, image: np.ndarray, rng: np.random.Generator | None) -> tuple:
        """The float32 frame data and its extra cards: the image, or its detector read-out."""
        image = np.asarray(image, dtype=np.float32)
        if self.detector is None:
            return image, {}
        exposure = self.detector.expose(image, self.photons, rng)
        extra = {
            "PHOTONS": float(self.photons),
            "GAIN": self.detector.gain,
            "BIAS": self.detector.bias,
            "NSATUR": int(exposure.saturated.sum()),
        }
        return exposure.data, extra
