"""The Fourier engine of the telescope-interferometer wavefront sensor (Henault 2005).

One job: frames from pupils and frames back to wavefront errors, in SI units.  Its rooms, each
importing only those above it in this list (tests/test_dependencies.py checks):

- :mod:`~tiwfs.optics.pupil`: the pupil grid, the geometry ``R, r, B``, apertures and their
  support, Zernike modes, phase screens;
- :mod:`~tiwfs.optics.io`: the detector :class:`~tiwfs.optics.io.frame.Frame`, FITS frames,
  cubes and WFE maps, TOML input;
- :mod:`~tiwfs.optics.propagation`: the forward model, from a two-arm pupil to detector frames
  (spectrum, source, detector, phase steps); simulation only;
- :mod:`~tiwfs.optics.retrieval`: the crossed-OTF sensor itself, which sees only frames and the
  known geometry (lobe sources, the plain and deconvolving solvers, unwrapping, calibration,
  two-wavelength pistons);
- :mod:`~tiwfs.optics.sensors`: the sensors it is compared with (Shack-Hartmann, focal-plane
  phase retrieval);
- :mod:`~tiwfs.optics.evaluation`: comparison with a known truth (never used by a retriever);
- :mod:`~tiwfs.optics.raytrace`: the sequential ray tracer.

Nothing here imports :mod:`tiwfs.configurations` or :mod:`tiwfs.analysis`.  The public names of
the rooms are re-exported lazily (PEP 562, through ``lazy_loader``): ``from tiwfs.optics import
Retriever`` imports :mod:`tiwfs.optics.retrieval.retriever` on first use, so that importing one
light module of the package (``tiwfs --help`` reads
:mod:`tiwfs.optics.retrieval.unwrap_methods`) does not load scipy and scikit-image.
"""

import importlib

import lazy_loader

#: The rooms whose public names this package re-exports (raytrace keeps its own namespace).
ROOMS = ("pupil", "io", "propagation", "retrieval", "sensors", "evaluation")

__getattr__, __dir__, __all__ = lazy_loader.attach(
    __name__,
    # Each room's __init__ only attaches its own lazy names: importing it loads no numerics.
    submod_attrs={room: importlib.import_module(f"{__name__}.{room}").__all__ for room in ROOMS},
)
