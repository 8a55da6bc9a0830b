"""Sequential ray tracing: surfaces, systems, paraxial data, OPD maps, Zernike fits, spots.

Modules, each with one job:

* :mod:`~optics.raytrace.namespace` - the element-wise functions shared by numpy and casadi;
* :mod:`~optics.raytrace.surfaces` - shapes, apertures, intersection, normals, Snell's law;
* :mod:`~optics.raytrace.placement` - frames, decenters and tilts;
* :mod:`~optics.raytrace.materials` - glass catalogue (Sellmeier);
* :mod:`~optics.raytrace.system` - the sequential system and its real-ray trace;
* :mod:`~optics.raytrace.paraxial` - first-order data;
* :mod:`~optics.raytrace.wavefront` - OPD, pupil maps on the Fourier grid, spot diagrams;
* :mod:`~optics.raytrace.prescription` - TOML prescriptions;
* :mod:`~optics.raytrace.report`, :mod:`~optics.raytrace.plots` - what ``tiwfs trace`` shows.
"""

from optics.raytrace.materials import CATALOGUE, ConstantIndex, Sellmeier, glass
from optics.raytrace.paraxial import FirstOrder, first_order
from optics.raytrace.prescription import load_prescription
from optics.raytrace.surfaces import CircularAperture, RectangularAperture, Shape
from optics.raytrace.system import CoordinateBreak, OpticalSystem, Surface, TraceResult
from optics.raytrace.wavefront import PupilMap, opd, opd_function, pupil_map, spot_diagram

__all__ = [
    "CATALOGUE",
    "CircularAperture",
    "ConstantIndex",
    "CoordinateBreak",
    "FirstOrder",
    "OpticalSystem",
    "PupilMap",
    "RectangularAperture",
    "Sellmeier",
    "Shape",
    "Surface",
    "TraceResult",
    "first_order",
    "glass",
    "load_prescription",
    "opd",
    "opd_function",
    "pupil_map",
    "spot_diagram",
]
