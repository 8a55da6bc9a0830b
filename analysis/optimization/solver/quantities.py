"""What objectives and constraints can use: each quantity as a casadi expression and as numbers.

Every quantity is one formula evaluated two ways: :meth:`Quantity.expression` on the
symbolic arm (casadi, exact derivatives) and :meth:`Quantity.value` at numbers through the
numpy engine (:func:`~tiwfs.optics.raytrace.wavefront.opd`, ``first_order``), so an optimum
can be re-traced independently and scipy can be run on the same problem.

======================== ===== ====================================================================
name                     unit  meaning
======================== ===== ====================================================================
``rms_wfe``              m     polychromatic RMS WFE: ``sqrt(mean over wavelengths and fields of
                               RMS^2)``, piston and the ``removed`` modes (``"tilt"``, ``"focus"``)
                               fitted out of each map
``zernike``              m     Noll ``term`` (unit RMS) at grid case ``case`` (0: the first
                               wavelength and field)
``efl``, ``bfl``         m     paraxial effective / back focal length at ``wavelength``
``f_number``             1     EFL over the entrance-pupil diameter
``center_thickness``     m     thickness after surface ``surface`` (1-based)
``edge_thickness``       m     the same at the clear semi-diameter of that surface (``thickness -
                               sag_k + sag_k+1``)
``total_length``         m     first vertex to the image surface (sum of thicknesses)
``chief_x``,             m     where the chief ray of grid case ``case`` (its wavelength and field)
``chief_y``                    lands: x, y in the image surface's own frame
``opd_between_arms``     m     reference chief path minus main chief path to the main image point
                               ``P``, the layout's untraced paths and path balance included (what
                               ``tiwfs layout`` prints): both arms traced symbolically
``amplitude_ratio``      1     ``C_A``, the layout's (mirror counts; the Michelson's power-
                               equivalent one): a constant, refused if a variable changes it
``coupling_efficiency``  1     the Michelson's fibre coupling efficiency: a constant, likewise
======================== ===== ====================================================================

The last three need both arms of a layout (``ArmModel.two_arms``: a degree-of-freedom study);
their numpy value is the layout code's own (``layout.perturbed(...).arms``).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from tiwfs.analysis.optimization.solver.models import ArmModel, TwoArmModel
from tiwfs.optics.raytrace.launch import trace_chief
from tiwfs.optics.raytrace.namespace import NUMPY, ArrayNamespace, casadi_namespace
from tiwfs.optics.raytrace.object_space import field_direction
from tiwfs.optics.raytrace.paraxial import first_order
from tiwfs.optics.raytrace.system import OpticalSystem
from tiwfs.optics.raytrace.wavefront import opd

#: Names of the modes ``rms_wfe`` can remove, as Noll indices.
REMOVABLE = {"piston": (1,), "tilt": (2, 3), "focus": (4,)}

#: Quantity names and their units.
UNITS = {
    "rms_wfe": "m",
    "zernike": "m",
    "efl": "m",
    "bfl": "m",
    "f_number": "",
    "center_thickness": "m",
    "edge_thickness": "m",
    "total_length": "m",
    "chief_x": "m",
    "chief_y": "m",
    "opd_between_arms": "m",
    "amplitude_ratio": "",
    "coupling_efficiency": "",
}

#: Quantities of both arms of a layout, and how the layout code gives each (numbers).
TWO_ARM = {
    "opd_between_arms": lambda layout: layout.arms.opd_between_arms,
    "amplitude_ratio": lambda layout: layout.arms.amplitude_ratio,
    "coupling_efficiency": lambda layout: layout.coupling,
}


class NotAnExpression(ValueError):
    """A quantity the variables reach in a way casadi can't follow: a degree of freedom that
    moves the other arm non-affinely, or a constant (C_A, the coupling) a variable changes."""


@dataclass(frozen=True)
class Quantity:
    """One quantity of :data:`UNITS` with its parameters.

    Attributes
    ----------
    name : str
    removed : tuple of int
        Noll modes fitted out (``rms_wfe``; piston always).
    term, case : int
        Noll index and grid case (``zernike``).
    wavelength : float, optional
        Metres (first-order quantities; default the grid's first wavelength).
    surface : int
        1-based surface number (thickness quantities).
    """

    name: str
    removed: tuple[int, ...] = (1,)
    term: int = 4
    case: int = 0  # a grid case: (wavelength, field) of the model's grid, wavelength-major
    wavelength: float | None = None
    surface: int = 1

    def __post_init__(self) -> None:
        if self.name not in UNITS:
            raise ValueError(f"unknown quantity {self.name!r}; known: {', '.join(UNITS)}")

    @property
    def unit(self) -> str:
        """SI unit of the quantity."""
        return UNITS[self.name]

    def expression(self, model: ArmModel, p: Any) -> Any:
        """The quantity as a casadi expression of the variables ``p``."""
        import casadi

        if self.name == "rms_wfe":
            residuals = self.residuals(model, p)
            return casadi.sqrt(casadi.sumsqr(residuals) / residuals.numel())
        if self.name == "zernike":
            return model.zernike(p, [self.term])[0, self.case]
        if self.name in TWO_ARM:
            arms = self._two_arms(model)
            try:
                if self.name == "opd_between_arms":
                    return arms.opd_between_arms(p)
                # No casadi model of C_A or the coupling: allowed where no variable moves it.
                return arms.constant(self.name, TWO_ARM[self.name])
            except ValueError as error:
                raise NotAnExpression(f"{self.name}: {error}") from None
        return self._formula(model.system_of(p), model, casadi_namespace())

    def residuals(self, model: ArmModel, p: Any) -> Any:
        """``rms_wfe``'s residual samples (points x cases, metres): its least-squares form."""
        return model.residuals(p, self.removed)

    def value(self, model: ArmModel, p: Sequence[float]) -> float:
        """The quantity at numbers ``p``, through the numpy engine."""
        if self.name in TWO_ARM:
            return float(TWO_ARM[self.name](self._two_arms(model).layout_at(p)))
        system = model.numeric(p)
        if self.name not in ("rms_wfe", "zernike"):
            return float(self._formula(system, model, NUMPY))
        samples = model.grid.samples
        x, y = samples.points()
        maps = [
            opd(system, x + samples.center[0], y + samples.center[1], f, w)[0]
            for w, f in model.grid.cases
        ]
        if self.name == "zernike":
            basis = samples.basis([self.term])
            return float(np.linalg.lstsq(basis, maps[self.case], rcond=None)[0][0])
        basis = samples.basis(sorted({1, *self.removed}))
        squares = []
        for values in maps:
            coefficients = np.linalg.lstsq(basis, values, rcond=None)[0]
            squares.append(np.mean((values - basis @ coefficients) ** 2))
        return float(np.sqrt(np.mean(squares)))

    def _two_arms(self, model: ArmModel) -> TwoArmModel:
        """Both arms of the model's layout, refusing what has no arms or no fibre."""
        arms = model.two_arms
        if arms is None:
            raise ValueError(f"{self.name} needs both arms of a layout: a degree-of-freedom study")
        if self.name == "coupling_efficiency" and not hasattr(arms.layout, "coupling"):
            raise ValueError(
                f"coupling_efficiency: the {arms.layout.KIND} layout has no fibre (Michelson only)"
            )
        return arms

    def _formula(self, system: OpticalSystem, model: ArmModel, ns: ArrayNamespace) -> Any:
        """First-order and geometric quantities: one formula for symbols and numbers."""
        if self.name in ("efl", "bfl", "f_number"):
            data = first_order(system, self.wavelength or model.grid.cases[0][0])
            return getattr(data, self.name)
        if self.name in ("chief_x", "chief_y"):
            wavelength, field = model.grid.cases[self.case]
            chief = chief_landing(system, field, wavelength, model.grid.samples.center, ns)
            return chief[0 if self.name == "chief_x" else 1]
        surfaces = system.surfaces
        if self.name == "total_length":
            return sum(s.thickness for s in surfaces[:-1])
        if not 1 <= self.surface < len(surfaces) - 1 + (self.name == "center_thickness"):
            raise ValueError(
                f"{self.name}: surface {self.surface} out of range 1..{len(surfaces) - 1}"
            )
        front = surfaces[self.surface - 1]
        if self.name == "center_thickness":
            return front.thickness
        aperture = front.aperture
        height = getattr(aperture, "semi_diameter", None) or system.entrance_pupil_diameter / 2
        back = surfaces[self.surface]
        return front.thickness - front.shape.sag(height, 0.0, ns) + back.shape.sag(height, 0.0, ns)


def chief_landing(
    system: OpticalSystem,
    field: tuple[float, float],
    wavelength: float,
    at: tuple[float, float],
    ns: ArrayNamespace,
) -> tuple[Any, Any, Any]:
    """The chief ray's landing on the image surface (its own frame, metres).

    The chief ray leaves the entrance-pupil point ``at`` (the beam's centre) along the field
    direction, every clear aperture ignored (an obscured telescope blocks its own chief ray);
    the same formula for numbers (``ns`` NUMPY) and casadi symbols.
    """
    return tuple(trace_chief(system, field_direction(field), wavelength, at, ns).position)
