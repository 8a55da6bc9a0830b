"""Design variables bound to a traced arm: a layout's degrees of freedom or a prescription's fields.

An :class:`ArmModel` is one arm of a design with named variables (SI) and its
:class:`~tiwfs.optics.raytrace.symbolic.SymbolicGrid`: the casadi functions of the variables
that objectives and constraints use (RMS WFE, Zernike terms, first-order data).

* :func:`layout_arm` binds degrees of freedom of a layout (``m2_decenter_x``, ...) to the
  element fields they move.  The binding is *found*, not restated: each degree of freedom
  is applied at two small values and the fields that changed must change affinely
  (``field = nominal + k value``; a radius error changes ``1 / curvature``).  So a binding
  is what the layout itself builds, and a degree of freedom that acts otherwise (a solved
  coordinate break) is refused by name.
* :func:`prescription_arm` varies the fields of a ``tiwfs trace`` prescription directly
  (``(element index, field)``, :data:`~tiwfs.optics.raytrace.symbolic.FIELDS`).
* :class:`TwoArmModel` (``ArmModel.two_arms`` of a layout arm) holds both arms on the same
  variables, each bound the same way (:func:`bound_arm`), for what relates them: the OPD
  between the arms as a casadi expression, ``C_A`` and the fibre coupling as checked constants.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from functools import cached_property
from typing import Any

import numpy as np

from tiwfs.optics.raytrace.launch import trace_chief
from tiwfs.optics.raytrace.namespace import casadi_namespace
from tiwfs.optics.raytrace.paraxial import FirstOrder, first_order
from tiwfs.optics.raytrace.symbolic import (
    FIELDS,
    PupilSamples,
    SymbolicGrid,
    chief_opd,
    current_value,
    fit_residual,
    numeric_system,
    residual_rms,
    substitute,
    zernike_terms,
)
from tiwfs.optics.raytrace.system import OpticalSystem

#: Probe steps of a binding, in the degree of freedom's SI unit (m or rad; conics and other
#: numbers): small enough to stay linear where the layout is affine, large enough for 1e-9.
PROBE = 1e-6

Binding = tuple[int, str, float, float]
"""``(element index, field, nominal value, coefficient)``: ``field = nominal + k value``."""


@dataclass(frozen=True)
class ArmModel:
    """One arm with named design variables, traced symbolically on a pupil grid.

    Attributes
    ----------
    names : tuple of str
        Variable names, the order of the parameter vector ``p`` (SI units).
    initial : ndarray
        The design's own values of the variables.
    grid : SymbolicGrid
        OPD samples over the pupil points x wavelengths x fields.
    system_of : callable
        ``p -> OpticalSystem`` (casadi column or numbers).
    two_arms : TwoArmModel, optional
        Both arms of the layout on the same variables (what relates the arms: the OPD
        between them, ``C_A``); ``None`` for a prescription.
    """

    names: tuple[str, ...]
    initial: np.ndarray
    grid: SymbolicGrid
    system_of: Callable[[Any], OpticalSystem]
    two_arms: TwoArmModel | None = None

    def rms(self, p: Any, removed: Sequence[int] = (1,)) -> Any:
        """Row of RMS WFE per grid case (metres) with the Noll ``removed`` modes fitted out.

        Piston (1) is always removed; add ``(2, 3)`` for tilt and ``4`` for focus.
        """
        return residual_rms(self.grid.opd(p), self.grid.samples.basis(sorted({1, *removed})))

    def residuals(self, p: Any, removed: Sequence[int] = (1,)) -> Any:
        """The OPD samples (points x cases, metres) with the Noll ``removed`` modes (and
        piston) fitted out of each case: the polychromatic RMS is their RMS."""
        return fit_residual(self.grid.opd(p), self.grid.samples.basis(sorted({1, *removed})))

    def residual_jacobian(self, p: Any, removed: Sequence[int] = (1,)) -> Any:
        """``d vec(residuals) / dp`` (:meth:`residuals`), from the grid's mapped one-ray
        Jacobians: the fit is linear, so each case's block is ``(I - B B^+) J_k``."""
        import casadi

        basis = self.grid.samples.basis(sorted({1, *removed}))
        count = basis.shape[0]
        jacobian = self.grid.jacobian(p)
        blocks = [
            fit_residual(jacobian[k * count : (k + 1) * count, :], basis)
            for k in range(len(self.grid.cases))
        ]
        return casadi.vertcat(*blocks)

    def zernike(self, p: Any, js: Sequence[int]) -> Any:
        """Noll coefficients (metres, unit RMS), one column per grid case."""
        return zernike_terms(self.grid.opd(p), self.grid.samples.basis(list(js)))

    def zernike_function(self, js: Sequence[int]):
        """casadi Function ``p -> (len(js), cases)``: :meth:`zernike` as one callable."""
        import casadi

        p = casadi.MX.sym("p", len(self.names))
        return casadi.Function("zernike", [p], [self.zernike(p, list(js))])

    def first_order(self, p: Any, wavelength: float | None = None) -> FirstOrder:
        """Paraxial data as expressions of ``p`` (EFL, BFL, f-number, pupils; metres)."""
        return first_order(self.system_of(p), wavelength or self.grid.cases[0][0])

    def numeric(self, p: Sequence[float]) -> OpticalSystem:
        """The arm's system at numeric values ``p`` (for the numpy engine)."""
        return numeric_system(self.system_of, p)


@dataclass(frozen=True)
class TwoArmModel:
    """Both arms of a layout on one set of degree-of-freedom variables: what relates them.

    Each arm is bound (:func:`bound_arm`) on first use, so that a study whose quantities
    need one arm is not refused for a degree of freedom that moves the other one
    non-affinely (the intermediate reference lens is solved for the telescope's EFL).

    Attributes
    ----------
    layout : tiwfs.configurations.layout.Layout
        The design at the start (its own perturbation included).
    names : tuple of str
        The variables, the order of ``p`` (SI, added to the layout's perturbation).
    bound : mapping of str to callable
        Arms already bound on these variables (the study's own arm, by :func:`layout_arm`),
        not probed again.
    """

    layout: Any
    names: tuple[str, ...]
    bound: Mapping[str, Callable[[Any], OpticalSystem]] = dataclasses.field(
        default_factory=dict, compare=False, repr=False
    )

    @cached_property
    def main_of(self) -> Callable[[Any], OpticalSystem]:
        """``p -> OpticalSystem`` of the main arm."""
        return self._bound("main")

    @cached_property
    def reference_of(self) -> Callable[[Any], OpticalSystem]:
        """``p -> OpticalSystem`` of the reference arm."""
        return self._bound("reference")

    def _bound(self, arm: str) -> Callable[[Any], OpticalSystem]:
        """:func:`bound_arm`, its refusal naming the arm (a study binds only its own)."""
        if arm in self.bound:
            return self.bound[arm]
        try:
            return bound_arm(self.layout, arm, self.names)
        except ValueError as error:
            raise ValueError(f"the {arm} arm: {error}") from None

    @cached_property
    def untraced(self) -> tuple[float, tuple[float, ...]]:
        """The reference arm's path outside the traced optics (a fibre and its stretcher,
        minus the path balance), metres: its start value and slope in each variable.

        Raises
        ------
        ValueError
            If a variable changes it non-affinely.
        """
        start = self.layout.arms.extra_reference_opd
        slopes = tuple(
            _slope(
                [start, *(self._moved(k, s * PROBE).arms.extra_reference_opd for s in (1, 2))],
                name,
                "the untraced path",
            )
            for k, name in enumerate(self.names)
        )
        return start, slopes

    def opd_between_arms(self, p: Any) -> Any:
        """Reference chief path minus main chief path to ``P`` (metres) as an expression of ``p``.

        :attr:`TwoArms.opd_between_arms <tiwfs.configurations.layout.TwoArms.opd_between_arms>`
        with both arms traced symbolically: the main chief ray gives ``P`` and its path, the
        reference chief ray is referred to them (:func:`chief_opd`), and the untraced path
        (:attr:`untraced`) is added.
        """
        wavelength = self.layout.wavelength
        main = self.main_of(p)
        chief = trace_chief(main, (0.0, 0.0, 1.0), wavelength, (0.0, 0.0), casadi_namespace())
        image_point = main.frames[-1].to_global(tuple(chief.position))
        arms = self.layout.arms
        # The start's sphere fixes the two signs, as SymbolicGrid fixes them.
        sphere = arms.reference_sphere
        travel = math.copysign(1.0, float(sphere.chief_direction[2]))
        traced = chief_opd(
            self.reference_of(p),
            wavelength,
            arms.reference_center,
            image_point,
            chief.opl,
            travel,
            math.copysign(1.0, sphere.radius),
        )
        start, slopes = self.untraced
        return traced + start + sum(k * p[i] for i, k in enumerate(slopes) if k)

    def layout_at(self, p: Sequence[float]):
        """The layout at numbers ``p`` (added to its own perturbation), built by the layout
        code itself: the independent numpy path of the two-arm quantities."""
        own = self.layout.perturbation
        values = {n: own.get(n, 0.0) + float(v) for n, v in zip(self.names, p, strict=True)}
        return self.layout.perturbed(**values)

    def _moved(self, k: int, value: float):
        """The layout with variable ``k`` alone at ``value`` (a probe)."""
        return self.layout_at(np.eye(len(self.names))[k] * value)

    def constant(self, name: str, value_of: Callable[[Any], float]) -> float:
        """``value_of(layout)`` at the start, for a quantity no variable may change.

        Raises
        ------
        ValueError
            Naming the variables that change it: it depends on them through a model that is
            not written in casadi (the fibre coupling's overlap integral), and a constant
            would fake its derivative.
        """
        start = value_of(self.layout)
        moving = [n for k, n in enumerate(self.names) if value_of(self._moved(k, PROBE)) != start]
        if moving:
            raise ValueError(
                f"{name} depends on {moving} through the fibre-coupling model, which is not "
                "a casadi expression: it can't be a quantity of a study varying them"
            )
        return start


def _probe(build: Callable[[dict], OpticalSystem], name: str) -> list[Binding]:
    """The element fields degree of freedom ``name`` moves, as affine bindings."""
    nominal, once, twice = (build({name: s * PROBE}) if s else build({}) for s in (0, 1, 2))
    if len(once.elements) != len(nominal.elements):
        raise ValueError(f"degree of freedom {name} changes the arm's elements: not a variable")
    bindings = []
    for index in range(len(nominal.elements)):
        for field in ("radius", "conic", "thickness", *FIELDS[4:]):
            try:
                values = [current_value(s, index, field) for s in (nominal, once, twice)]
            except AttributeError:  # a coordinate break has no shape
                continue
            if values[1] == values[0] == values[2] or not np.isfinite(values[0]):
                continue
            slope = _slope(values, name, f"element {index} ({field})")
            bindings.append((index, field, values[0], slope))
    return bindings


def _slope(values: Sequence[float], name: str, what: str) -> float:
    """``d value / d name`` from ``values`` at 0, :data:`PROBE` and twice it, which must lie
    on a line (to rounding of the value itself).

    Raises
    ------
    ValueError
        If they don't: ``name`` moves ``what`` non-linearly.
    """
    first, second = values[1] - values[0], values[2] - values[0]
    if not abs(second - 2 * first) <= 1e-6 * abs(second) + 1e-15 * max(1.0, abs(values[0])):
        raise ValueError(
            f"degree of freedom {name} moves {what} non-linearly (the layout solves for "
            "it): it can't be a design variable"
        )
    return first / PROBE


def _refuse_main_movers(layout, start: dict, names: Sequence[str]) -> None:
    """Refuse reference-arm variables that move the main arm (hence the image point P)."""
    main = layout.arms.main
    moving = [
        name
        for name in names
        if layout.perturbed(**{**start, name: start.get(name, 0.0) + PROBE}).arms.main != main
    ]
    if moving:
        raise ValueError(
            f"{moving} move the main arm, hence its image point: vary them on the main arm"
        )


def layout_arm(
    layout,
    arm: str,
    names: Sequence[str],
    *,
    n: int = 24,
    wavelengths: Sequence[float] | None = None,
    fields: Sequence[tuple[float, float]] = ((0.0, 0.0),),
) -> ArmModel:
    """The ``"main"`` or ``"reference"`` arm of a layout with degrees of freedom as variables.

    Parameters
    ----------
    layout : tiwfs.configurations.layout.Layout
        The design (its own perturbation is the starting point: variables add to it).
    arm : {"main", "reference"}
    names : sequence of str
        Degrees of freedom of the layout (``layout.degrees_of_freedom``).
    n : int
        Pupil grid size over the arm's pupil (``arm_statistics``' grid).
    wavelengths : sequence of float, optional
        Metres; default the layout's wavelength.

    Raises
    ------
    ValueError
        For an unknown arm or degree of freedom, one that moves surfaces non-affinely, or
        a reference-arm variable that moves the main arm (its image point would move too).
    """
    if arm not in ("main", "reference"):
        raise ValueError(f"arm must be 'main' or 'reference', got {arm!r}")
    unknown = [name for name in names if name not in layout.degrees_of_freedom]
    if unknown:
        known = ", ".join(sorted(layout.degrees_of_freedom))
        raise ValueError(f"unknown degree(s) of freedom {unknown}; known: {known}")
    system_of = bound_arm(layout, arm, names)
    arms = layout.arms
    base = getattr(arms, arm)
    if arm == "reference":
        _refuse_main_movers(layout, dict(layout.perturbation), names)

    center = arms.reference_center if arm == "reference" else (0.0, 0.0)
    radius = arms.geometry.reference_radius if arm == "reference" else arms.geometry.pupil_radius
    extra = {}
    if arm == "reference":
        # Both arms are referred to the main image point P and the main chief ray's path.
        sphere, n_image = arms.reference_sphere, base.media(layout.wavelength)[-1][1]
        extra = {
            "center": tuple(arms.image_point),
            "path_to_center": sphere.chief_opl + n_image * sphere.radius,
        }
    grid = SymbolicGrid(
        system_of,
        np.zeros(len(names)),
        PupilSamples(n, radius, center),
        [layout.wavelength] if wavelengths is None else wavelengths,
        fields,
        **extra,
    )
    two_arms = TwoArmModel(layout, tuple(names), {arm: system_of})
    return ArmModel(tuple(names), np.zeros(len(names)), grid, system_of, two_arms)


def bound_arm(layout, arm: str, names: Sequence[str]) -> Callable[[Any], OpticalSystem]:
    """``p -> OpticalSystem``: the ``arm`` of ``layout`` with the degrees of freedom ``names``
    (SI, added to the layout's own perturbation) bound to the element fields they move.

    Raises
    ------
    ValueError
        For a degree of freedom that moves the arm's surfaces non-affinely.
    """
    start = dict(layout.perturbation)

    def build(changes: dict) -> OpticalSystem:
        values = {k: start.get(k, 0.0) + changes.get(k, 0.0) for k in {*start, *changes}}
        return getattr(layout.perturbed(**values).arms, arm)

    bindings = {name: _probe(build, name) for name in names}
    base = getattr(layout.arms, arm)

    def system_of(p: Any) -> OpticalSystem:
        changes: dict[tuple[int, str], Any] = {}
        for k, name in enumerate(names):
            for index, field, nominal, coefficient in bindings[name]:
                previous = changes.get((index, field), nominal)
                changes[(index, field)] = previous + coefficient * p[k]
        return substitute(base, changes)

    return system_of


def prescription_arm(
    system: OpticalSystem,
    variables: Mapping[str, tuple[int, str]],
    *,
    n: int = 24,
    radius: float | None = None,
    wavelengths: Sequence[float] | None = None,
    fields: Sequence[tuple[float, float]] | None = None,
    refocus: bool = False,
) -> ArmModel:
    """A prescription with element fields as named variables (their start: the prescription).

    Parameters
    ----------
    variables : mapping
        ``name -> (element index, field)``, fields of :data:`FIELDS`.
    radius : float, optional
        Pupil radius sampled; default half the entrance-pupil diameter.
    wavelengths, fields : optional
        Default the system's own.
    refocus : bool
        Re-solve the thickness before the image surface at paraxial focus for every ``p``
        (the prescription's ``"paraxial focus"`` solve kept live, as an expression).
    """
    from tiwfs.optics.raytrace.files.prescription import paraxial_focus

    names = tuple(variables)
    initial = np.array([current_value(system, i, f) for i, f in variables.values()])

    def system_of(p: Any) -> OpticalSystem:
        changed = substitute(system, {key: p[k] for k, key in enumerate(variables.values())})
        return paraxial_focus(changed) if refocus else changed

    grid = SymbolicGrid(
        system_of,
        initial,
        PupilSamples(n, radius or system.entrance_pupil_diameter / 2),
        system.wavelengths if wavelengths is None else wavelengths,
        system.field_angles if fields is None else fields,
    )
    return ArmModel(names, initial, grid, system_of)
