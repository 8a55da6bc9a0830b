"""The two-arm pupil of the telescope-interferometer (Henault 2005, eq. 1).

The pupil plane holds the main arm (the telescope, amplitude ``A_R`` and WFE ``Delta``)
centred on the origin and the reference arm (amplitude ``A_r = C_A A_R`` and its own OPD, so
that its aberrations can be studied) centred on the baseline vector.  A WFE multiplies the
field by ``exp(+i 2 pi Delta / lambda)``.  :class:`TwoArmPupil` holds both arms on the whole
pupil grid; :class:`CroppedPupil` is both arms on the bounding box of their support, which is
what the propagators of :mod:`tiwfs.optics.propagation.forward` transform.  This module is
simulation only: retrieval lives in :mod:`tiwfs.optics.retrieval.retriever` and never sees these
fields.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, replace
from functools import cached_property

import numpy as np

from tiwfs.optics.propagation.fourier import lit_runs, support_slices
from tiwfs.optics.pupil.apertures import Aperture, CircularPupil, transmission
from tiwfs.optics.pupil.grid import PupilGrid
from tiwfs.optics.pupil.sampling import Geometry, require_positive

#: Rows and columns of a box of the pupil grid.
Region = tuple[slice, slice]


@dataclass(frozen=True, eq=False)
class CroppedPupil:
    """Both arms on the bounding box ``region`` of ``grid``: what the propagators transform.

    Parameters
    ----------
    grid : PupilGrid
        The full pupil grid.
    region : tuple of slice
        Rows and columns of the box; the field is zero outside it.
    amplitude : ndarray
        Real amplitude of both arms on the box.
    opd : ndarray
        OPD of both arms on the box, metres (0 where nothing transmits).
    reference : ndarray of bool
        Where the reference arm transmits: the pixels that a phase step moves.
    """

    grid: PupilGrid
    region: Region
    amplitude: np.ndarray
    opd: np.ndarray
    reference: np.ndarray

    def coordinates(self) -> tuple[np.ndarray, np.ndarray]:
        """Broadcastable ``(x, y)`` (m) of the box's pixels."""
        x, y = self.grid.coordinates()
        return x[:, self.region[1]], y[self.region[0], :]

    def field(
        self,
        wavelength: float,
        tilt: tuple[float, float] | None = None,
        dtype: np.dtype = np.complex128,
    ) -> np.ndarray:
        """Complex field ``a exp(i 2 pi (OPD + alpha . (x, y)) / lambda)`` on the box (eq. 1).

        ``tilt`` is the direction ``alpha = (ax, ay)`` (radians) of an off-axis source point.
        ``dtype`` complex64 gives the single-precision field that the propagators transform,
        four times faster than rounding the double-precision one.
        """
        opd = self.opd
        if tilt is not None:
            x, y = self.coordinates()
            opd = opd + tilt[0] * x + tilt[1] * y
        if np.dtype(dtype) == np.complex128:
            return self.amplitude * np.exp((2j * np.pi / wavelength) * opd)
        # The phase is reduced to [-pi, pi] in double precision first, so that the single-
        # precision field keeps its phase to ~1e-7 rad however many waves the OPD spans.  Only
        # the lit columns are computed: the gap between the arms (57 % of case 1's box) is
        # dark whatever its OPD.
        field = np.zeros(opd.shape, dtype=np.complex64)
        for columns in self._lit_columns:
            phase = (2 * np.pi / wavelength) * opd[:, columns]
            phase -= (2 * np.pi) * np.rint(phase / (2 * np.pi))
            phase = phase.astype(np.float32)
            np.cos(phase, out=field.real[:, columns])
            np.sin(phase, out=field.imag[:, columns])
            field[:, columns] *= self.amplitude[:, columns].astype(np.float32)
        return field

    @cached_property
    def _lit_columns(self) -> list[slice]:
        """The runs of the box's columns where something transmits."""
        return lit_runs(self.amplitude.any(axis=0))

    def stepped(self, piston: float) -> CroppedPupil:
        """The same pupil with ``piston`` metres added to the reference arm's OPD."""
        return replace(self, opd=self.opd + piston * self.reference)


#: An OPD given as an array on the pupil grid, or as a function of coordinates (m) relative
#: to the arm's own centre.
OpdSpec = np.ndarray | Callable[[np.ndarray, np.ndarray], np.ndarray] | None


@dataclass(frozen=True)
class ArmField:
    """One interferometer arm on the pupil grid.

    Parameters
    ----------
    amplitude : ndarray
        Real amplitude transmission (0 outside the arm), indexed ``[y, x]``.
    opd : ndarray
        Optical path difference in metres (same shape).
    """

    amplitude: np.ndarray
    opd: np.ndarray


@dataclass(frozen=True)
class TwoArmPupil:
    """Main and reference arms sampled on one ``n x n`` pupil grid of pixel ``pixel`` metres."""

    pixel: float
    main: ArmField
    reference: ArmField
    geometry: Geometry

    @property
    def shape(self) -> tuple[int, int]:
        return self.main.amplitude.shape

    @property
    def grid(self) -> PupilGrid:
        """The ``n x n`` pupil grid, origin on index ``n // 2``."""
        return PupilGrid(self.shape[0], self.pixel)

    def coordinates(self) -> tuple[np.ndarray, np.ndarray]:
        """Broadcastable ``(x, y)`` pupil coordinates (m), origin on index ``n // 2``."""
        return self.grid.coordinates()

    def cropped(self, region: tuple[slice, slice] | None = None) -> CroppedPupil:
        """Both arms on ``region`` (default :attr:`support`), as the forward model takes them.

        The support box is built once per pupil: every frame and phase step of it reuses it.
        """
        if region is None:
            return self._on_support
        return self._crop(region)

    @cached_property
    def _on_support(self) -> CroppedPupil:
        return self._crop(self.support)

    def _crop(self, region: tuple[slice, slice]) -> CroppedPupil:
        return CroppedPupil(
            self.grid,
            region,
            self.main.amplitude[region] + self.reference.amplitude[region],
            self.main.opd[region] + self.reference.opd[region],
            self.reference.amplitude[region] > 0,
        )

    def field(self, wavelength: float, region: tuple[slice, slice] | None = None) -> np.ndarray:
        """Total complex pupil field (eq. 1), on the whole grid or on ``region`` only."""
        return self.cropped(region or (slice(None), slice(None))).field(wavelength)

    @cached_property
    def support(self) -> tuple[slice, slice]:
        """Bounding box of both arms."""
        return support_slices(self.main.amplitude + self.reference.amplitude)


def _evaluate_opd(opd: OpdSpec, x: np.ndarray, y: np.ndarray, shape, name: str) -> np.ndarray:
    if opd is None:
        return np.zeros(shape)
    if callable(opd):
        return np.broadcast_to(np.asarray(opd(x, y), dtype=float), shape)
    opd = np.asarray(opd, dtype=float)
    if opd.shape != shape:
        raise ValueError(f"{name} must have the pupil grid shape {shape}, got {opd.shape}")
    return opd


def two_arm_pupil(
    n: int,
    pixel: float,
    geometry: Geometry,
    main_opd: OpdSpec = None,
    reference_opd: OpdSpec = None,
    main_aperture: Aperture | None = None,
    amplitude_ratio: float = 1.0,
    oversample: int = 1,
) -> TwoArmPupil:
    """Sample both arms on an ``n x n`` grid.

    Parameters
    ----------
    n : int
        Grid size.
    pixel : float
        Pupil pixel (m).
    geometry : Geometry
        Radii and baseline; the reference arm is a disk of ``geometry.reference_radius``.
    main_opd, reference_opd : ndarray or callable, optional
        WFE of each arm in metres: an ``(n, n)`` array, or ``f(x, y)`` of coordinates relative
        to the arm's centre.  ``None`` means a perfect arm.
    main_aperture : Aperture, optional
        Main pupil shape centred on the origin; default a disk of ``geometry.pupil_radius``.
    amplitude_ratio : float
        ``C_A = A_r / A_R`` (eq. 8a).
    oversample : int
        Sub-pixel factor for grey anti-aliased edges (1 = hard edges).
    """
    require_positive(pixel=pixel, amplitude_ratio=amplitude_ratio)
    grid = PupilGrid(n, pixel)
    shape = grid.shape
    x, y = grid.coordinates()
    bx, by = geometry.baseline_vector
    # The reference disk must lie inside the pixels 0 .. n-1, or its edge would be cut silently.
    grid.check_disk_inside("reference pupil", (bx, by), geometry.reference_radius)
    aperture = main_aperture or CircularPupil(geometry.pupil_radius)
    main_amplitude = transmission(aperture, x, y, pixel, oversample)
    if not main_amplitude.any():
        raise ValueError("the main pupil is empty on this grid: no pixel transmits")
    reference_amplitude = amplitude_ratio * transmission(
        CircularPupil(geometry.reference_radius), x - bx, y - by, pixel, oversample
    )
    if not reference_amplitude.any():
        raise ValueError(
            f"the reference pupil (r = {geometry.reference_radius:g} m) covers no pixel of "
            f"{pixel:g} m"
        )
    # Each arm's OPD lives only where that arm transmits, so the two never leak into each other.
    arms = []
    for name, opd_spec, amplitude, (ox, oy) in (
        ("main_opd", main_opd, main_amplitude, (x, y)),
        ("reference_opd", reference_opd, reference_amplitude, (x - bx, y - by)),
    ):
        values = _evaluate_opd(opd_spec, ox, oy, shape, name)
        transmits = amplitude > 0
        if not np.isfinite(values[transmits]).all():
            raise ValueError(f"{name} is not finite (NaN or inf) where the arm transmits")
        arms.append(ArmField(amplitude, np.where(transmits, values, 0.0)))
    main, reference = arms
    return TwoArmPupil(pixel, main, reference, geometry)
