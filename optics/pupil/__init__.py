"""The pupil and its aberrations: the grid, the geometry, the apertures, Zernike modes, screens.

- :mod:`.grid` (the pupil grid, origin on index ``n // 2``) and :mod:`.sampling` (the
  instrument's geometry ``R, r, B`` and its focal sampling);
- :mod:`.apertures` (circular, obscured, segmented pupils, grey edges) and :mod:`.support`
  (the main pupil's known support: obscuration, spiders, segments);
- the aberrations: :mod:`.zernike` (Noll-ordered modes, fits) and :mod:`.screens` (seeded
  Kolmogorov / von Karman phase screens).

Everything else in :mod:`tiwfs.optics` builds on these; they import nothing of it.

The names below are re-exported lazily (PEP 562, through ``lazy_loader``).
"""

import lazy_loader

__getattr__, __dir__, __all__ = lazy_loader.attach(
    __name__,
    submod_attrs={
        "apertures": ["Aperture", "CircularPupil", "HexSegmentedPupil"],
        "grid": ["PupilGrid"],
        "sampling": ["Geometry", "Sampling"],
        "screens": ["phase_screen"],
        "support": ["PupilSupport"],
        "zernike": ["noll_to_nm", "synthesize", "zernike_basis"],
    },
)
