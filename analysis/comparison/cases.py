"""The wavefronts every sensor of the comparison measures: the same maps, the same pupils.

Three families (issue 15):

* ``table1-case1`` .. ``table1-case4``: the four cases of Henault 2005 Table 1, built by
  :func:`tiwfs.analysis.paper.cases.build_input` and cropped from its 1024-pixel grid to the
  pupil plus a small margin (the same pixel, so the maps are identical samples);
* ``segments-0.5`` and ``segments-2.0``: an 18-segment pupil (two rings of hexagons, no centre
  segment) whose segments have seeded uniform pistons up to +-lambda/2 and +-2 lambda;
* ``defocus-W``: a pure defocus of ``W`` waves peak-to-valley, the dynamic-range ramp.

A case holds the TRUE wavefront (``phase``, radians at ``wavelength``); sensors use it only to
build the field they measure (simulation), never in their reconstruction, and the harness
(:mod:`tiwfs.analysis.comparison.harness`) scores against it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from tiwfs.analysis.paper.cases import ARRAY_SIZE, CASES, PUPIL_DIAMETER, build_input
from tiwfs.optics.pupil.apertures import Aperture, CircularPupil, HexSegmentedPupil
from tiwfs.optics.pupil.grid import PupilGrid
from tiwfs.optics.sensors.focal_plane import defocus_phase

#: Pupil pixels left around the pupil on every side of a case grid (room for grey edges).
MARGIN = 2

#: The segmented cases: the wavelength, the samples across the pupil and the gap of case 3 of
#: Table 1 (1 um, 129 samples), two rings of segments without the central one (18).
SEGMENT_WAVELENGTH = 1.0e-6  # m
SEGMENT_SAMPLES = 129
SEGMENT_GAP_PIXELS = 2
SEGMENT_SEED = 15

#: The defocus ramp runs on case 1's pupil (129 samples, 632.8 nm).
DEFOCUS_WAVELENGTH = 0.6328e-6  # m
DEFOCUS_SAMPLES = 129

#: The cases of the default run and of ``--quick``, by name.
DEFAULT_CASES = (
    "table1-case1",
    "table1-case2",
    "table1-case3",
    "table1-case4",
    "segments-0.5",
    "segments-2.0",
    "defocus-0.5",
    "defocus-2.0",
    "defocus-8.0",
    "defocus-16.0",
    "defocus-32.0",
)
QUICK_CASES = ("table1-case1", "segments-2.0")


@dataclass(frozen=True)
class ComparisonCase:
    """One wavefront and its pupil, the same for every sensor.

    Attributes
    ----------
    name : str
        ``"table1-case2"``, ``"segments-0.5"``, ``"defocus-3.0"``, ...
    wavelength : float
        Wavelength of the measurement (m); ``phase`` is in radians at it.
    grid : PupilGrid
        The pupil-plane grid of ``amplitude`` and ``phase``; the pupil is centred on its origin.
    amplitude : ndarray
        Main-pupil transmission on ``grid`` (0..1): the known geometry.
    phase : ndarray
        The TRUE wavefront, radians on ``grid`` (0 outside the pupil); only to build the field.
    segments : HexSegmentedPupil or None
        The segment layout (the same object as ``aperture``) for piston scoring; None when the
        pupil is not segmented.
    aperture : Aperture
        The main pupil as geometry, which ``amplitude`` samples (what a retriever is told).
    radius : float
        Outer radius ``R`` of the main pupil (m).
    note : str
        Where the wavefront comes from.
    """

    name: str
    wavelength: float
    grid: PupilGrid
    amplitude: np.ndarray
    phase: np.ndarray
    segments: HexSegmentedPupil | None
    aperture: Aperture
    radius: float
    note: str = ""

    @property
    def support(self) -> np.ndarray:
        """Boolean map of the pupil pixels that transmit (``amplitude > 0``)."""
        return self.amplitude > 0

    @property
    def opd(self) -> np.ndarray:
        """The true wavefront in metres of OPD on ``grid``."""
        return self.phase * (self.wavelength / (2 * math.pi))

    @property
    def transmitted_area(self) -> float:
        """Area (m^2) of the main pupil weighted by its intensity transmission ``amplitude^2``."""
        return float(np.sum(self.amplitude**2)) * self.grid.pixel**2


def _label(value: float) -> str:
    """A case name's number: one decimal at least (``2.0``, ``0.5``), more when it has them."""
    return f"{value:.1f}" if round(value, 1) == value else f"{value:g}"


def _case_grid(samples: int, pixel: float) -> PupilGrid:
    """A grid of ``samples + 2 MARGIN`` pixels (even), the origin on its centre index."""
    n = samples + 2 * MARGIN
    return PupilGrid(n + n % 2, pixel)


def _crop(big: np.ndarray, grid: PupilGrid) -> np.ndarray:
    """The window of a :data:`ARRAY_SIZE` map (origin ``ARRAY_SIZE // 2``) that ``grid`` covers."""
    start = ARRAY_SIZE // 2 - int(grid.origin)
    return big[start : start + grid.n, start : start + grid.n].copy()


def table1_case(number: int) -> ComparisonCase:
    """Case ``number`` (1..4) of Henault 2005 Table 1, on a grid just larger than its pupil."""
    paper = CASES[number - 1]
    truth = build_input(paper)
    grid = _case_grid(paper.pupil_samples, paper.pupil_pixel)
    x, y = grid.coordinates()
    amplitude = truth.aperture.inside(x, y).astype(float)
    phase = _crop(truth.wfe, grid) * (2 * math.pi / paper.wavelength) * amplitude
    segments = truth.aperture if isinstance(truth.aperture, HexSegmentedPupil) else None
    return ComparisonCase(
        f"table1-case{number}",
        paper.wavelength,
        grid,
        amplitude,
        phase,
        segments,
        truth.aperture,
        PUPIL_DIAMETER / 2,
        f"Henault 2005 Table 1 case {number} ({paper.title}): {truth.note}",
    )


def segment_case(amplitude_waves: float, seed: int = SEGMENT_SEED) -> ComparisonCase:
    """18 hexagonal segments with pistons drawn uniformly in ``+-amplitude_waves`` waves.

    The draw is seeded (``seed``), so every sensor and every run sees the same pistons.
    """
    if not (math.isfinite(amplitude_waves) and amplitude_waves > 0):
        raise ValueError(f"segment piston amplitude must be > 0 waves, got {amplitude_waves!r}")
    pixel = PUPIL_DIAMETER / SEGMENT_SAMPLES
    grid = _case_grid(SEGMENT_SAMPLES, pixel)
    radius = (SEGMENT_SAMPLES - 1) / 2 * pixel  # the pixel-centre radius, as Table 1's cases
    pupil = HexSegmentedPupil.inscribed(
        radius, rings=2, gap=SEGMENT_GAP_PIXELS * pixel, include_centre=False
    )
    pistons = np.random.default_rng(seed).uniform(-1, 1, len(pupil.centres)) * amplitude_waves
    x, y = grid.coordinates()
    amplitude = pupil.inside(x, y).astype(float)
    phase = pupil.segment_opd(x, y, 2 * math.pi * pistons)  # radians: pistons in waves x 2 pi
    return ComparisonCase(
        f"segments-{_label(amplitude_waves)}",
        SEGMENT_WAVELENGTH,
        grid,
        amplitude,
        phase,
        pupil,
        pupil,
        PUPIL_DIAMETER / 2,
        f"18 segments (2 rings, no centre, {SEGMENT_GAP_PIXELS}-pixel gaps), pistons uniform "
        f"in +-{amplitude_waves:g} waves (seed {seed})",
    )


def defocus_case(ptv_waves: float) -> ComparisonCase:
    """A pure defocus ``ptv_waves rho^2`` waves over case 1's pupil (PTV ``ptv_waves``)."""
    if not (math.isfinite(ptv_waves) and ptv_waves > 0):
        raise ValueError(f"defocus must be > 0 waves PTV, got {ptv_waves!r}")
    pixel = PUPIL_DIAMETER / DEFOCUS_SAMPLES
    grid = _case_grid(DEFOCUS_SAMPLES, pixel)
    radius = (DEFOCUS_SAMPLES - 1) / 2 * pixel
    aperture = CircularPupil(radius)
    x, y = grid.coordinates()
    amplitude = aperture.inside(x, y).astype(float)
    # Normalised on the farthest pixel centre inside (those on the rim are outside,
    # docs/conventions.md), so that the sampled map's PTV is the case's.
    reach = math.sqrt(float((x**2 + y**2)[amplitude > 0].max()))
    phase = defocus_phase(grid, reach, ptv_waves) * amplitude
    return ComparisonCase(
        f"defocus-{_label(ptv_waves)}",
        DEFOCUS_WAVELENGTH,
        grid,
        amplitude,
        phase,
        None,
        aperture,
        PUPIL_DIAMETER / 2,
        f"defocus of {ptv_waves:g} waves PTV over case 1's pupil",
    )


def build_case(name: str) -> ComparisonCase:
    """The case of a name: ``table1-caseN`` (N = 1..4), ``segments-A``, ``defocus-W``.

    Raises
    ------
    ValueError
        Naming the case, when it is none of these forms or its number does not parse.
    """
    family, _, value = name.partition("-")
    try:
        if family == "table1" and value in ("case1", "case2", "case3", "case4"):
            return table1_case(int(value[-1]))
        if family == "segments":
            return segment_case(float(value))
        if family == "defocus":
            return defocus_case(float(value))
    except ValueError as error:
        raise ValueError(f"case {name!r}: {error}") from None
    raise ValueError(
        f"case {name!r} is none of table1-case1..table1-case4, segments-A (A waves of piston, "
        "> 0) or defocus-W (W waves PTV, > 0)"
    )
