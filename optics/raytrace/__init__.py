"""Sequential ray tracing: surfaces, systems, paraxial data, OPD maps, Zernike fits, spots.

Modules, each with one job:

* :mod:`~tiwfs.optics.raytrace.namespace` - the element-wise functions shared by numpy and casadi;
* :mod:`~tiwfs.optics.raytrace.surfaces` - shapes, apertures, intersection, normals, Snell's law;
* :mod:`~tiwfs.optics.raytrace.placement` - frames, decenters and tilts;
* :mod:`~tiwfs.optics.raytrace.materials` - glass catalogue (Sellmeier);
* :mod:`~tiwfs.optics.raytrace.system` - the sequential system and its real-ray trace;
* :mod:`~tiwfs.optics.raytrace.kernel` - that trace compiled (numba) for numeric systems;
* :mod:`~tiwfs.optics.raytrace.paraxial` - first-order data;
* :mod:`~tiwfs.optics.raytrace.wavefront` - OPD, pupil maps on the Fourier grid, spot diagrams;
* :mod:`~tiwfs.optics.raytrace.symbolic` - a pupil grid traced as casadi expressions (optimisation);
* :mod:`~tiwfs.optics.raytrace.prescription` - TOML prescriptions;
* :mod:`~tiwfs.optics.raytrace.prescription_export` - a system written as a TOML prescription;
* :mod:`~tiwfs.optics.raytrace.zemax`, :mod:`~tiwfs.optics.raytrace.zemax_export` - Zemax ``.zmx``
  lens files read and written;
* :mod:`~tiwfs.optics.raytrace.agf` - Zemax ``.agf`` glass catalogues;
* :mod:`~tiwfs.optics.raytrace.report`, :mod:`~tiwfs.optics.raytrace.plots` - what ``tiwfs trace``
shows.
"""

from tiwfs.optics.raytrace.agf import read_agf
from tiwfs.optics.raytrace.materials import CATALOGUE, ConstantIndex, Sellmeier, glass
from tiwfs.optics.raytrace.paraxial import FirstOrder, first_order
from tiwfs.optics.raytrace.prescription import load_prescription
from tiwfs.optics.raytrace.surfaces import CircularAperture, RectangularAperture, Shape
from tiwfs.optics.raytrace.system import CoordinateBreak, OpticalSystem, Surface, TraceResult
from tiwfs.optics.raytrace.wavefront import PupilMap, opd, opd_function, pupil_map, spot_diagram
from tiwfs.optics.raytrace.zemax import load_zmx
from tiwfs.optics.raytrace.zemax_export import write_zmx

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
    "load_zmx",
    "opd",
    "opd_function",
    "pupil_map",
    "read_agf",
    "spot_diagram",
    "write_zmx",
]
