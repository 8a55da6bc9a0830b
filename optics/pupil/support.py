"""The main pupil's support as data: obscuration, spiders and hexagonal segments.

A frame records the support it was made with (FITS cards OBSCUR, NSPIDER, SPIDERW, SEGRINGS,
SEGGAP, docs/conventions.md section 7) so that the retrieval can rebuild the same
:class:`~tiwfs.optics.pupil.apertures.Aperture` from the frame alone: :meth:`PupilSupport.aperture`
is that construction, written once.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields

import numpy as np

from tiwfs.optics.pupil.apertures import Aperture, CircularPupil, HexSegmentedPupil

#: Caps on the support counts a design file or a FITS header may ask for: far above any real
#: instrument, low enough that building the pupil stays quick (a vane or a segment ring costs
#: a pass over the grid).
MAX_SPIDERS, MAX_SEGMENT_RINGS = 64, 30


def _is_count(value) -> bool:
    return isinstance(value, (int, np.integer)) and not isinstance(value, bool)


@dataclass(frozen=True)
class PupilSupport:
    """Shape of the main pupil inside its radius ``R`` (all zero: a clear disk).

    Parameters
    ----------
    obscuration : float
        Central obscuration radius over ``R``, in ``[0, 1)``.
    spiders : int
        Number of radial spider vanes (>= 0).
    spider_width : float
        Full vane width, metres (>= 0; > 0 when there are vanes).
    segment_rings : int
        Rings of hexagonal segments around the central one (>= 0; 0: a monolithic mirror).
        A segmented pupil is the largest one inscribed in ``R``, and ignores the obscuration
        and spiders.
    segment_gap : float
        Gap between segments, metres (>= 0).
    """

    obscuration: float = 0.0
    spiders: int = 0
    spider_width: float = 0.0
    segment_rings: int = 0
    segment_gap: float = 0.0

    def __post_init__(self) -> None:
        if not (math.isfinite(self.obscuration) and 0 <= self.obscuration < 1):
            raise ValueError(f"obscuration must lie in [0, 1) of R, got {self.obscuration!r}")
        for name in ("spiders", "segment_rings"):
            value = getattr(self, name)
            if not _is_count(value) or value < 0:
                raise ValueError(f"{name} must be an integer >= 0, got {value!r}")
        for name in ("spider_width", "segment_gap"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value >= 0):
                raise ValueError(f"{name} must be finite and >= 0 m, got {value!r}")
        if self.spiders and not self.spider_width > 0:
            raise ValueError(
                f"spider_width must be > 0 m with {self.spiders} spiders, got {self.spider_width!r}"
            )

    def aperture(self, radius: float) -> Aperture:
        """The main pupil of radius ``radius`` (m) with this support, centred on the origin."""
        if self.segment_rings:
            return HexSegmentedPupil.inscribed(radius, self.segment_rings, gap=self.segment_gap)
        return CircularPupil(
            radius,
            obscuration_radius=self.obscuration * radius,
            spider_vanes=self.spiders,
            spider_width=self.spider_width,
        )

    def nonzero(self) -> dict[str, float]:
        """The fields that differ from a clear disk, by name (what a frame header records)."""
        return {f.name: getattr(self, f.name) for f in fields(self) if getattr(self, f.name)}
