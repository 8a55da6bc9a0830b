"""Input and output: the frame a detector records, its FITS files and their cards, TOML input.

- :mod:`.frame` (:class:`~.frame.Frame`: the image and the geometry it was taken with);
- :mod:`.fits_io` (frames, phase-stepped cubes and WFE maps as FITS files) with the cards of
  :mod:`.fits_header`; :mod:`.toml_input` (quantities with units in TOML files);
- :mod:`.atomic_files` (files written whole or not at all).

The names below are re-exported lazily (PEP 562, through ``lazy_loader``).
"""

import lazy_loader

__getattr__, __dir__, __all__ = lazy_loader.attach(
    __name__,
    submod_attrs={
        "atomic_files": ["replace_atomically", "write_text_atomically"],
        "fits_io": [
            "FitsKeywordError",
            "WfeMap",
            "read_frame",
            "read_frame_cube",
            "read_wfe",
            "write_frame",
            "write_frame_cube",
            "write_wfe",
        ],
        "frame": ["Frame"],
    },
)
