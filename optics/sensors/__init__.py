"""The other wavefront sensors the crossed-OTF sensor is compared with.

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
        "phase_retrieval": ["FocalRetrieval", "error_reduction", "phase_diversity"],
        "shack_hartmann": ["LensletArray", "LensletGeometry"],
        "shack_hartmann_spots": ["expose_spots"],
        "slope_reconstruction": ["SouthwellReconstructor", "ZernikeReconstructor"],
    },
)
