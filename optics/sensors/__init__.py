"""The other wavefront sensors the crossed-OTF sensor is compared with.

Each is a first-class sensor with the crossed-OTF :class:`~tiwfs.optics.retrieval.retriever.
Retriever`'s shape: built once from what the instrument knows, then ``retrieve(frame)`` returns
a :class:`~tiwfs.optics.sensors.sensor_map.SensorMap` (WFE in metres, mask, coordinates, the
method and what it computed):

- :class:`~tiwfs.optics.sensors.shack_hartmann_retriever.ShackHartmannRetriever` (lenslets,
  centroids, zonal or modal reconstruction);
- :class:`~tiwfs.optics.sensors.focal_plane_retriever.GerchbergSaxtonRetriever` and
  :class:`~tiwfs.optics.sensors.focal_plane_retriever.PhaseDiversityRetriever`.

Their pieces:

- Shack-Hartmann: :mod:`.shack_hartmann` (the lenslet array and its geometry),
  :mod:`.shack_hartmann_spots` (its spots through a detector), :mod:`.centroiding` (spot
  slopes) and :mod:`.slope_reconstruction` (zonal and modal reconstructors);
- focal-plane phase retrieval of a single pupil: :mod:`.focal_plane` (its image, defocus
  diversity) and :mod:`.phase_retrieval` (Gerchberg-Saxton error reduction, phase
  diversity).

The names below are re-exported lazily (PEP 562, through ``lazy_loader``).
"""

import lazy_loader

__getattr__, __dir__, __all__ = lazy_loader.attach(
    __name__,
    submod_attrs={
        "centroiding": ["Slopes", "measure_slopes"],
        "focal_plane": ["FocalPlane", "defocus_phase", "focal_image"],
        "focal_plane_retriever": ["GerchbergSaxtonRetriever", "PhaseDiversityRetriever"],
        "phase_retrieval": ["FocalRetrieval", "error_reduction", "phase_diversity"],
        "sensor_map": ["SensorMap"],
        "shack_hartmann": ["LensletArray", "LensletGeometry"],
        "shack_hartmann_retriever": ["ShackHartmannRetriever"],
        "shack_hartmann_spots": ["expose_spots"],
        "slope_reconstruction": ["SouthwellReconstructor", "ZernikeReconstructor"],
    },
)
