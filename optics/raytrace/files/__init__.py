"""Lens files in and out: TOML prescriptions, Zemax ``.zmx`` lens files and ``.agf`` catalogues.

* :mod:`.prescription` reads TOML prescriptions and :mod:`.prescription_export` writes a system
  as one;
* :mod:`.zemax` reads sequential ``.zmx`` files, its records (:mod:`.zemax_records`), header
  (:mod:`.zemax_header`), fields (:mod:`.zemax_fields`) and thickness solves
  (:mod:`.zemax_solves`) each in their own module; :mod:`.zemax_export` writes them;
* :mod:`.agf` reads Zemax ``.agf`` glass catalogues.

Each turns a file into the :class:`~tiwfs.optics.raytrace.system.OpticalSystem` of the ray
engine (or back) and imports nothing of the engine's callers.
"""

from tiwfs.optics.raytrace.files.agf import read_agf
from tiwfs.optics.raytrace.files.prescription import load_prescription, parse_prescription
from tiwfs.optics.raytrace.files.prescription_export import write_prescription
from tiwfs.optics.raytrace.files.zemax import load_zmx, parse_zmx
from tiwfs.optics.raytrace.files.zemax_export import write_zmx

__all__ = [
    "load_prescription",
    "load_zmx",
    "parse_prescription",
    "parse_zmx",
    "read_agf",
    "write_prescription",
    "write_zmx",
]
