"""What every layout shares: the two ray-traced arms, their maps, C_A and the OPD between arms.

A layout is an immutable design (:class:`Layout` subclasses in :mod:`fizeau`,
:mod:`intermediate`, :mod:`michelson`) plus a perturbation: named degrees of freedom with
their values (SI: metres, radians).  :meth:`Layout.perturbed` returns a new layout; the
nominal one is never changed.  :meth:`Layout.arms` traces both arms into a :class:`TwoArms`.

Both arms are referred to one point: the main arm's chief-ray image point ``P`` on the common
image plane.  Each arm's OPD is its optical path to ``P`` (through a reference sphere centred
on ``P`` and passing through that arm's exit pupil) minus the main chief ray's, so the main
map is the telescope's WFE, and the reference map holds the reference arm's WFE, its tilt
(a reference image off ``P``) and, as its piston, the OPD between the arms.
"""

from __future__ import annotations

import warnings
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field, replace
from typing import Any, ClassVar

import numpy as np

from tiwfs.configurations.checks import require_fraction
from tiwfs.configurations.degrees_of_freedom import DegreesOfFreedom
from tiwfs.configurations.telescope import Telescope
from tiwfs.optics.evaluation import metrics
from tiwfs.optics.propagation.two_arm import TwoArmPupil, two_arm_pupil
from tiwfs.optics.pupil import zernike
from tiwfs.optics.pupil.apertures import Aperture
from tiwfs.optics.pupil.grid import PupilGrid
from tiwfs.optics.pupil.sampling import Geometry
from tiwfs.optics.raytrace.launch import chief_ray
from tiwfs.optics.raytrace.paraxial import first_order
from tiwfs.optics.raytrace.system import OpticalSystem
from tiwfs.optics.raytrace.wavefront import ReferenceSphere, opd, reference_sphere


class cached_property:
    """A computed-once attribute, like :func:`functools.cached_property` but without its lock.

    Before Python 3.12 the functools version holds one lock per property for *all*
    instances, so two threads (dask workers of one process) computing nested cached values
    of different layouts deadlock.  Layout values are deterministic: a race just computes
    one twice.
    """

    def __init__(self, function) -> None:
        self.function = function
        self.__doc__ = function.__doc__

    def __set_name__(self, owner, name: str) -> None:
        self.name = name

    def __get__(self, instance, owner=None):
        if instance is None:
            return self
        value = self.function(instance)
        instance.__dict__[self.name] = value
        return value


@dataclass(frozen=True)
class TwoArms:
    """Both arms of a layout, traced, referred to the main arm's image point.

    Attributes
    ----------
    main, reference : OpticalSystem
        The arms; the reference is traced through entrance-pupil points
        ``reference_center + (xi, eta)``.
    reference_center : tuple of float
        ``(x, y)`` of the reference pupil in the main entrance pupil's coordinates (``(B, 0)``).
    geometry : Geometry
        ``R``, ``r`` and ``B`` for the Fourier engine.
    main_support : Aperture
        Main pupil shape (obscuration, spiders, segments).
    amplitude_ratio : float
        ``C_A``.
    reference_profile : callable, optional
        Reference amplitude across its pupil relative to its centre (Gaussian for a fibre);
        ``None`` for a uniform disk.
    extra_reference_opd : float
        Optical path the reference arm adds outside the traced optics (a fibre), metres.
    wavelength : float
        Metres.
    main_reflections, reference_reflections : int
        Mirrors met in each arm.
    """

    main: OpticalSystem
    reference: OpticalSystem
    reference_center: tuple[float, float]
    geometry: Geometry
    main_support: Aperture
    amplitude_ratio: float
    wavelength: float
    main_reflections: int
    reference_reflections: int
    reference_profile: Callable[[np.ndarray, np.ndarray], np.ndarray] | None = None
    extra_reference_opd: float = 0.0
    main_extra_opd: Callable[[np.ndarray, np.ndarray], np.ndarray] | None = None

    @cached_property
    def _main_chief(self):
        """The main arm's chief ray, traced once (image point and both spheres need it)."""
        return chief_ray(self.main, (0.0, 0.0), None)

    @cached_property
    def image_point(self) -> np.ndarray:
        """Global position of the main chief ray on the image plane, metres."""
        local = tuple(c[0] for c in self._main_chief.position)
        return np.array(self.main.frames[-1].to_global(local), dtype=float)

    @cached_property
    def main_sphere(self) -> ReferenceSphere:
        """The main arm's reference sphere (centre ``P``, chief OPD 0)."""
        return reference_sphere(self.main, wavelength=self.wavelength)

    @cached_property
    def reference_sphere(self) -> ReferenceSphere:
        """The reference arm's sphere: centre ``P``, OPD 0 on the main chief ray's path."""
        return reference_sphere(
            self.reference,
            wavelength=self.wavelength,
            center=tuple(self.image_point),
            path_to_center=float(self._main_chief.opl[0]),
            chief_at=self.reference_center,
        )

    def main_map(self, x: np.ndarray, y: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Main-arm OPD (metres) and ray validity at entrance-pupil points inside ``R``."""
        x, y = np.broadcast_arrays(np.asarray(x, float), np.asarray(y, float))
        values, valid = self._traced(
            self.main, self.main_sphere, x, y, (0.0, 0.0), self.geometry.pupil_radius
        )
        if self.main_extra_opd is not None:
            values = np.where(valid, values + self.main_extra_opd(x, y), 0.0)
        return values, valid

    def reference_map(self, xi: np.ndarray, eta: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Reference-arm OPD (metres, piston included) and validity at ``(xi, eta)`` from its
        pupil centre, inside ``r``."""
        xi, eta = np.broadcast_arrays(np.asarray(xi, float), np.asarray(eta, float))
        values, valid = self._traced(
            self.reference,
            self.reference_sphere,
            xi,
            eta,
            self.reference_center,
            self.geometry.reference_radius,
        )
        return np.where(valid, values + self.extra_reference_opd, 0.0), valid

    def _traced(self, system, sphere, x, y, center, radius):
        """OPD and validity of ``system`` at ``center + (x, y)`` inside ``radius``."""
        # A hair beyond the radius so that grey edge pixels of the Fourier grid get a value.
        inside = x**2 + y**2 <= (1.0001 * radius) ** 2
        values, valid = np.zeros(x.shape), np.zeros(x.shape, dtype=bool)
        if inside.any():
            values[inside], valid[inside] = opd(
                system,
                x[inside] + center[0],
                y[inside] + center[1],
                wavelength=self.wavelength,
                sphere=sphere,
            )
        return values, valid

    @cached_property
    def opd_between_arms(self) -> float:
        """Reference chief path minus main chief path to ``P``, metres (traced once per arms).

        Raises
        ------
        ValueError
            If the reference chief ray is vignetted (the arm's apertures miss its beam).
        """
        values, valid = self.reference_map(np.zeros(1), np.zeros(1))
        if not valid[0]:
            raise ValueError("the reference arm's chief ray is vignetted: check its apertures")
        return float(values[0])

    def reference_miss(self) -> np.ndarray:
        """``(x, y)`` of the reference chief ray on the image plane minus ``P``, metres: the
        reference image's miss of the main one, which pointing nulls."""
        cx, cy = self.reference_center
        chief = chief_ray(self.reference, (0.0, 0.0), None, (cx, cy))
        landing = self.reference.frames[-1].to_global(tuple(c[0] for c in chief.position))
        return np.array(landing[:2]) - self.image_point[:2]

    def pupil(self, n: int, pupil_pixel: float, oversample: int = 1) -> TwoArmPupil:
        """Both arms on the Fourier engine's ``n x n`` grid (pixel ``pupil_pixel``).

        Pixels whose ray is vignetted in the ray model transmit nothing.
        """
        x, y = PupilGrid(n, pupil_pixel).mesh()
        bx, by = self.geometry.baseline_vector
        main_opd, main_valid = self.main_map(x, y)
        reference_opd, reference_valid = self.reference_map(x - bx, y - by)
        pupil = two_arm_pupil(
            n,
            pupil_pixel,
            self.geometry,
            main_opd=main_opd,
            reference_opd=reference_opd,
            main_aperture=self.main_support,
            amplitude_ratio=self.amplitude_ratio,
            oversample=oversample,
        )
        profile = reference_valid.astype(float)
        if self.reference_profile is not None:
            profile = profile * self.reference_profile(x - bx, y - by)
        return replace(
            pupil,
            main=replace(pupil.main, amplitude=pupil.main.amplitude * main_valid),
            reference=replace(pupil.reference, amplitude=pupil.reference.amplitude * profile),
        )


@dataclass(frozen=True)
class Layout:
    """Base of the three layouts: a design plus a perturbation of named degrees of freedom.

    Parameters
    ----------
    perturbation : mapping
        Degrees of freedom (:attr:`degrees_of_freedom`) and their values, SI.
    balance : float, optional
        The nominal design's path balance; ``None`` (default) solves it
        (:attr:`path_balance`).
    allow_overlap : bool
        Accept ``B <= 3R + r`` with a warning (baseline sweeps).
    telescope : Telescope
        The main telescope (required).
    baseline : float
        ``B``, metres, along ``+x``.
    reference_radius : float
        ``r``, metres.
    wavelength : float
        Metres.
    reflectivity : float
        Intensity reflectance of every mirror.

    Notes
    -----
    Subclasses set :attr:`DEGREES_OF_FREEDOM` (their kind's registry, from
    :mod:`~tiwfs.configurations.degrees_of_freedom`), :attr:`POINTING` (the two tilts that
    steer the reference image) and implement :meth:`_build`.
    """

    perturbation: Mapping[str, float] = field(default_factory=dict)
    balance: float | None = None
    allow_overlap: bool = False
    telescope: Telescope | None = None
    baseline: float = 1.0
    reference_radius: float = 0.025
    wavelength: float = 632.8e-9
    reflectivity: float = 0.97

    DEGREES_OF_FREEDOM: ClassVar[DegreesOfFreedom] = DegreesOfFreedom()
    #: The two degrees of freedom that steer the reference image (the re-pointing compensator).
    POINTING: ClassVar[tuple[str, str]]
    KIND: ClassVar[str] = ""
    #: Fields that the nominal design (the one the path balance is taken on) resets.
    SETTINGS: ClassVar[dict[str, float]] = {"delay_setting": 0.0}

    def __post_init__(self) -> None:
        if self.telescope is None:
            raise ValueError("a telescope is required")
        unknown = sorted(set(self.perturbation) - set(self.degrees_of_freedom))
        if unknown:
            raise ValueError(
                f"unknown degree(s) of freedom {unknown} for the {self.KIND} layout; "
                f"known: {', '.join(sorted(self.degrees_of_freedom))}"
            )
        for name, value in self.perturbation.items():
            if not np.isfinite(value):
                raise ValueError(f"perturbation {name} must be finite, got {value}")
        object.__setattr__(self, "perturbation", dict(self.perturbation))
        check_two_arm_geometry(
            self.telescope.radius, self.reference_radius, self.baseline, self.allow_overlap
        )
        require_fraction("reflectivity", self.reflectivity, "(0, 1]")

    def perturbed(self, **changes: float) -> Layout:
        """A new layout with these degrees of freedom set (others kept); self is unchanged."""
        return replace(self, perturbation={**self.perturbation, **changes}, **self._nominal())

    def _nominal(self) -> dict[str, Any]:
        """What the nominal design fixes once (its path balance), carried to derived layouts."""
        return {"balance": self.path_balance}

    def at_wavelength(self, wavelength: float) -> Layout:
        """The same built instrument seen at another wavelength (its lenses keep the shape
        solved at the design wavelength, the path balance stays): for chromatic studies."""
        design = getattr(self, "design_wavelength", None) or self.wavelength  # type: ignore
        fixed = {"design_wavelength": design} if hasattr(self, "design_wavelength") else {}
        return replace(self, wavelength=wavelength, **fixed, **self._nominal())

    def _nominal_copy(self, **fixed: Any) -> Layout:
        """The unperturbed design at zero settings, with ``fixed`` nominal quantities."""
        return replace(self, perturbation={}, **self.SETTINGS, **fixed)

    def with_settings(self, **settings: float) -> Layout:
        """A new layout with actuator settings changed (e.g. ``delay_setting``)."""
        unknown = sorted(set(settings) - set(self.SETTINGS))
        if unknown:
            raise ValueError(f"unknown setting(s) {unknown}; known: {sorted(self.SETTINGS)}")
        return replace(self, **self._nominal(), **settings)

    @cached_property
    def path_balance(self) -> float:
        """Fixed path the main arm adds (not traced) to balance the nominal design, metres.

        The OPD between the arms of the nominal layout, at zero actuator settings: once it is
        balanced, :attr:`TwoArms.opd_between_arms` shows what settings and errors add.  A
        positive value means the reference arm is geometrically longer.
        """
        if self.balance is not None:
            return self.balance
        return self._nominal_copy(balance=0.0).arms.opd_between_arms

    @classmethod
    def registry(cls, telescope: Telescope) -> DegreesOfFreedom:
        """The degrees of freedom of this kind of layout on ``telescope``: the kind's
        (:attr:`DEGREES_OF_FREEDOM`) and, for a segmented M1, one piston per segment
        (``segment_piston_k``)."""
        return cls.DEGREES_OF_FREEDOM | telescope.segment_degrees_of_freedom

    @cached_property
    def degrees_of_freedom(self) -> DegreesOfFreedom:
        """This layout's degrees of freedom (:meth:`registry` of its telescope)."""
        return self.registry(self.telescope)

    def dof(self, name: str) -> float:
        """Current value of one degree of freedom (0 when not perturbed)."""
        if name not in self.degrees_of_freedom:
            raise KeyError(f"{name!r} is not a degree of freedom of the {self.KIND} layout")
        return float(self.perturbation.get(name, 0.0))

    @cached_property
    def arms(self) -> TwoArms:
        """Both arms traced and path-balanced (computed once per layout object)."""
        arms = self._build()
        pistons = [
            self.perturbation.get(name, 0.0) for name in self.telescope.segment_degrees_of_freedom
        ]
        if any(pistons):
            # Segment pistons only add to the main arm's OPD: the reference arm never crosses
            # the segmented part of M1.
            segments = self.telescope.pupil_support()
            arms = replace(
                arms,
                main_extra_opd=lambda x, y: segments.segment_opd(x, y, np.asarray(pistons)),
            )
        return replace(arms, extra_reference_opd=arms.extra_reference_opd - self.path_balance)

    def _build(self) -> TwoArms:  # pragma: no cover - every subclass overrides it
        raise NotImplementedError

    def _two_arms(
        self,
        main: OpticalSystem,
        reference: OpticalSystem,
        amplitude_ratio: float,
        reference_reflections: int,
        **extra: Any,
    ) -> TwoArms:
        """The arms of :meth:`_build`, with what every layout shares: the reference pupil at
        ``(B, 0)``, the telescope's geometry and support, two main-arm reflections."""
        return TwoArms(
            main=main,
            reference=reference,
            reference_center=(self.baseline, 0.0),
            geometry=Geometry(self.telescope.radius, self.reference_radius, self.baseline),
            main_support=self.telescope.pupil_support(),
            amplitude_ratio=amplitude_ratio,
            wavelength=self.wavelength,
            main_reflections=2,
            reference_reflections=reference_reflections,
            **extra,
        )

    def actuator(self) -> tuple[str, float, float, float]:
        """``(setting name, current value, stroke, step)`` of the path actuator, metres."""
        line = self.delay_line  # type: ignore[attr-defined]
        return "delay_setting", self.delay_setting, line.stroke, line.step  # type: ignore

    def reachable_setting(self, wanted: float) -> tuple[float, bool]:
        """The path-actuator setting nearest ``wanted`` (m), and whether ``wanted`` is in range.

        The setting is rounded to the actuator's step, then stopped at the ends of its
        stroke (+-stroke / 2); ``in_range`` says whether the rounded setting lay within it.
        """
        _, _, stroke, step = self.actuator()
        setting = round(wanted / step) * step if step > 0 else wanted
        in_range = abs(setting) <= stroke / 2
        # An actuator stops at the end of its stroke: what it can't reach stays as OPD.
        return min(max(setting, -stroke / 2), stroke / 2), in_range

    def zeroing_setting(self) -> dict[str, Any]:
        """The actuator setting that zeroes the OPD between arms, rounded to its step.

        Returns ``name``, ``setting`` (m; clamped to +-stroke / 2), ``residual`` (the OPD
        left, m) and ``in_range`` (whether the wanted setting lay within the stroke).
        """
        name, current, _, _ = self.actuator()
        setting, in_range = self.reachable_setting(current - self.arms.opd_between_arms)
        return {
            "name": name,
            "setting": setting,
            "residual": self.arms.opd_between_arms + (setting - current),
            "in_range": in_range,
        }

    def summary(self, terms: int = 11, n: int = 64) -> dict[str, Any]:
        """First-order data, WFE and Zernike terms of each arm, OPD and delay setting (SI)."""
        arms = self.arms
        result: dict[str, Any] = {
            "layout": self.KIND,
            "wavelength": arms.wavelength,
            "baseline": arms.geometry.baseline,
            "pupil_radius": arms.geometry.pupil_radius,
            "reference_radius": arms.geometry.reference_radius,
            "amplitude_ratio": arms.amplitude_ratio,
            "main_reflections": arms.main_reflections,
            "reference_reflections": arms.reference_reflections,
            "opd_between_arms": arms.opd_between_arms,
            "path_balance": self.path_balance,
            "zeroing_setting": self.zeroing_setting(),
        }
        data = first_order(arms.main, arms.wavelength)
        result["main_first_order"] = {"efl": data.efl, "bfl": data.bfl, "f_number": data.f_number}
        for name, function, radius in (
            ("main", arms.main_map, arms.geometry.pupil_radius),
            ("reference", arms.reference_map, arms.geometry.reference_radius),
        ):
            result[name] = arm_statistics(function, radius, arms.wavelength, terms, n)
        return result


def arm_statistics(function, radius: float, wavelength: float, terms: int, n: int) -> dict:
    """RMS (piston removed; and piston + tilt removed) and Zernike terms of an arm's OPD map.

    ``function(x, y)`` returns ``(opd, valid)``; only valid rays inside ``radius`` count.
    """
    x, y = PupilGrid(n, 2 * radius / (n - 2)).mesh()
    values, valid = function(x, y)
    mask = valid & (x**2 + y**2 <= radius**2)
    if not mask.any():
        raise ValueError("every ray of this arm is vignetted")
    js = list(range(1, terms + 1))
    coefficients = zernike.fit(values, mask, x, y, radius, js)
    return {
        "rms_wfe": metrics.rms(values, mask),
        "rms_wfe_tilt_removed": metrics.rms(metrics.remove_tilt(values, mask, x, y), mask),
        "zernike": {str(j): float(c) for j, c in zip(js, coefficients, strict=True)},
    }


def check_two_arm_geometry(
    pupil_radius: float, reference_radius: float, baseline: float, allow_overlap: bool = False
) -> None:
    """Reject sizes the Fourier engine can't use, naming the value and the limit.

    ``allow_overlap`` turns the lobe-separation error into a warning (baseline sweeps).
    """
    if not reference_radius > 0:
        raise ValueError(f"reference_radius must be > 0 m, got {reference_radius}")
    if not reference_radius < pupil_radius:
        raise ValueError(
            f"reference_radius {reference_radius} m must be smaller than the pupil radius "
            f"{pupil_radius} m"
        )
    minimum = 3 * pupil_radius + reference_radius
    if not baseline > minimum:
        message = (
            f"baseline {baseline} m must exceed 3R + r = {minimum:g} m (lobe separation, eq. 14)"
        )
        if not allow_overlap:
            raise ValueError(message)
        warnings.warn(message + ": the lobes overlap", RuntimeWarning, stacklevel=4)
    if not np.isfinite(baseline):
        raise ValueError(f"baseline must be finite, got {baseline}")
