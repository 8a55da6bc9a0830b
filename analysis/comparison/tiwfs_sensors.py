"""The telescope-interferometer rows of the comparison: plain, deconvolved, phase-shifting, and
two-wavelength for segments.

Configuration (the paper's, so that the rows are the sensor Henault 2005 validated): the
1024 x 1024 frame, ``F = 5 m``, ``B = 1 m``, ``C_A = 1``, the detector pitch that makes the OTF
pixel equal to the case's pupil pixel, and the reference diameter of the Table 1 case the
wavefront comes from (case 1's 50 mm for the defocus ramp, case 3's 25 mm for the segments).
Phase shifting takes the four steps 0, pi/2, pi, 3 pi/2; the two-wavelength row adds
``lambda_2 = 1.1 lambda_1`` on the same detector (synthetic wavelength ``11 lambda_1``).

Photons: the main pupil transmits the budget; the reference hole (``C_A^2 pi r^2``, its pixels
on the grid) receives light at the same density on top of it, as a second aperture beside the
telescope would.  Stepped frames share the measurement's photons equally, and so do the two
wavelengths.  Each frame is the forward model's noiseless image read out by
:data:`~tiwfs.analysis.comparison.sensors.DETECTOR`; the retriever sees the frames and the known
pupil support only.
"""

from __future__ import annotations

import math
import time
import warnings
from collections.abc import Callable
from dataclasses import dataclass, replace

import numpy as np
from scipy.interpolate import RegularGridInterpolator

from tiwfs.analysis.comparison.cases import ComparisonCase
from tiwfs.analysis.comparison.sensors import SensorResult, photon_density, read_out
from tiwfs.analysis.paper.cases import ARRAY_SIZE, BASELINE, CASES, FOCAL_LENGTH
from tiwfs.optics.io.frame import Frame
from tiwfs.optics.propagation.forward import ForwardModel
from tiwfs.optics.propagation.two_arm import two_arm_pupil
from tiwfs.optics.pupil.sampling import Geometry, Sampling
from tiwfs.optics.retrieval.phase_shift import FOUR_STEPS
from tiwfs.optics.retrieval.retriever import DeconvolutionWarning, Retrieval, Retriever
from tiwfs.optics.retrieval.two_wavelength import (
    segment_labels,
    segment_phases,
    two_wavelength_estimate,
)
from tiwfs.optics.retrieval.unwrap import wrap_phase

#: lambda_2 / lambda_1 of the two-wavelength row.
SECOND_WAVELENGTH_RATIO = 1.1


def reference_diameter(case: ComparisonCase) -> float:
    """The reference-hole diameter (m) of the Table 1 case the wavefront comes from."""
    family, _, value = case.name.partition("-")
    number = {"table1": int(value[-1]) if value else 1, "segments": 3}.get(family, 1)
    return CASES[number - 1].reference_diameter


def case_sampling(case: ComparisonCase, wavelength: float) -> Sampling:
    """The detector whose OTF pixel is the case's pupil pixel at ``case.wavelength``."""
    pitch = Sampling.from_pupil_pixel(
        ARRAY_SIZE, case.wavelength, FOCAL_LENGTH, case.grid.pixel
    ).pixel_pitch
    return Sampling(ARRAY_SIZE, wavelength, FOCAL_LENGTH, pitch)


def _main_opd(case: ComparisonCase, pixel: float):
    """The case's OPD for a pupil grid of ``pixel``: embedded when it is the case's own pixel,
    otherwise read at the new positions (nearest sample for segments, whose steps must stay
    sharp; linear otherwise)."""
    if math.isclose(pixel, case.grid.pixel, rel_tol=1e-12):
        opd = np.zeros((ARRAY_SIZE, ARRAY_SIZE))
        start = ARRAY_SIZE // 2 - int(case.grid.origin)
        opd[start : start + case.grid.n, start : start + case.grid.n] = case.opd
        return opd
    axis = case.grid.axis()
    method = "nearest" if case.segments is not None else "linear"
    reader = RegularGridInterpolator(
        (axis, axis), case.opd, method=method, bounds_error=False, fill_value=0.0
    )

    def opd(x: np.ndarray, y: np.ndarray) -> np.ndarray:
        x, y = np.broadcast_arrays(x, y)
        return reader(np.stack([y.ravel(), x.ravel()], axis=-1)).reshape(x.shape)

    return opd


#: The noiseless frames of the last case simulated in this process, by wavelength and steps:
#: a case's frames are the same at every photon budget and for every row that reads them
#: (plain, deconvolved, the two-wavelength row's lambda_1), so each is drawn once per case.
_NOISELESS: dict = {}


def noiseless_frames(
    case: ComparisonCase, wavelength: float, steps: tuple[float, ...] | None
) -> tuple[list[Frame], tuple[float, float]]:
    """The forward model's noiseless frames of ``case`` at ``wavelength`` (one per step).

    Returns
    -------
    frames : list of Frame
        Noiseless images (any normalisation), computed once per case, wavelength and steps.
    areas : tuple of float
        The transmitted areas (m^2, ``sum amplitude^2`` times the pixel area) of the main
        pupil and of the reference hole.
    """
    case_key = (case.name, case.grid.n, case.grid.pixel, case.phase.tobytes())
    if _NOISELESS.get("case") != case_key:
        _NOISELESS.clear()  # one case at a time: a phase-shifting case holds 4 frames of 1024^2
        _NOISELESS["case"] = case_key
    key = (float(wavelength), steps)
    if key not in _NOISELESS:
        sampling = case_sampling(case, wavelength)
        geometry = Geometry(case.radius, reference_diameter(case) / 2, BASELINE)
        pixel = sampling.pupil_pixel
        pupil = two_arm_pupil(
            ARRAY_SIZE, pixel, geometry, main_opd=_main_opd(case, pixel),
            main_aperture=case.aperture,
        )  # fmt: skip
        areas = tuple(
            float(np.sum(arm.amplitude**2)) * pixel**2 for arm in (pupil.main, pupil.reference)
        )
        _NOISELESS[key] = (ForwardModel(sampling).frames(pupil, steps), areas)
    return _NOISELESS[key]


def simulate_frames(
    case: ComparisonCase,
    wavelength: float,
    photons: float,
    steps: tuple[float, ...] | None,
    rng: np.random.Generator,
) -> tuple[list[Frame], float]:
    """The read-out frames of one wavelength, sharing ``photons`` of main-pupil light.

    Returns
    -------
    frames : list of Frame
        One per phase step (one unstepped frame for ``steps=None``), data in e-.
    received : float
        Photons all these frames received, the reference hole's included.
    """
    noiseless, areas = noiseless_frames(case, wavelength, steps)
    # The budget is the main pupil's light; the reference receives the same density on top.
    received = photons / areas[0] * sum(areas)
    share = received / len(noiseless)
    frames = [
        replace(frame, data=read_out(frame.data, share, rng).astype(np.float32))
        for frame in noiseless
    ]
    return frames, received


def on_case_grid(retrieval: Retrieval, case: ComparisonCase) -> np.ndarray:
    """A retrieval's WFE as radians at ``case.wavelength`` on ``case.grid``, NaN off its map.

    Raises
    ------
    ValueError
        If the retrieval's pixels do not fall on the case grid's.
    """
    columns = retrieval.x / case.grid.pixel + case.grid.origin
    rows = retrieval.y / case.grid.pixel + case.grid.origin
    for name, index in (("x", columns), ("y", rows)):
        if np.abs(index - np.round(index)).max() > 1e-6:
            raise ValueError(f"retrieval {name} coordinates are not on the case grid")
    columns, rows = np.round(columns).astype(int), np.round(rows).astype(int)
    keep_c = (columns >= 0) & (columns < case.grid.n)
    keep_r = (rows >= 0) & (rows < case.grid.n)
    phase = np.full(case.grid.shape, np.nan)
    values = retrieval.wfe[np.ix_(keep_r, keep_c)] * (2 * math.pi / retrieval.wavelength)
    phase[np.ix_(rows[keep_r], columns[keep_c])] = values
    return phase


@dataclass(frozen=True)
class TiwfsSensor:
    """One retrieval method of :data:`~tiwfs.optics.retrieval.retriever.METHODS` on the paper's
    layout; ``simulate`` draws its frames (:func:`simulate_frames`, or another path with its
    signature)."""

    name: str
    method: str = "plain"
    steps: tuple[float, ...] | None = None
    simulate: Callable = simulate_frames

    def measure(
        self, case: ComparisonCase, photons: float, rng: np.random.Generator
    ) -> SensorResult:
        """Frames of ``case`` (``photons`` through the main pupil), retrieved by ``method``."""
        photon_density(case, photons)  # checks the budget
        frames, received = self.simulate(case, case.wavelength, photons, self.steps, rng)
        pixels = sum(frame.data.size for frame in frames)
        if self.steps is None:
            retriever = Retriever.for_frame(frames[0], self.method, support=case.aperture)
            data = frames[0]
        else:
            retriever = Retriever.for_frames(frames, self.steps, self.method, support=case.aperture)
            data = frames
        start = time.perf_counter()  # the retriever's set-up is once per instrument
        try:
            with warnings.catch_warnings():
                # A fallback is recorded in the result (method, fell_back, the model), row by row.
                warnings.simplefilter("ignore", DeconvolutionWarning)
                retrieval = retriever.retrieve(data)
        except ValueError as error:  # no measurable fringes at this photon count
            seconds = time.perf_counter() - start
            return SensorResult(
                None, pixels, received, seconds, str(error), requested_method=self.method
            )
        seconds = time.perf_counter() - start
        note = f"{len(frames)} frame(s) of {ARRAY_SIZE}^2, unwrap {retrieval.unwrap}"
        if retrieval.fell_back:
            note += f"; fell back to {retrieval.method}: {retrieval.acceptance.reason}"
        phase = on_case_grid(retrieval, case)
        verdict = retrieval.acceptance
        return SensorResult(
            phase, pixels, received, seconds, None, note, retrieval.method, retrieval.fell_back,
            requested_method=retrieval.requested_method,
            reference_model=None if verdict is None else verdict.reference_model,
            reference_kernel=None if verdict is None else verdict.kernel,
            interior=None if verdict is None else verdict.interior,
            apodization=retrieval.apodization,
        )  # fmt: skip


@dataclass(frozen=True)
class TwoWavelengthSensor:
    """Plain retrievals at ``lambda_1`` and ``1.1 lambda_1``, segment pistons by the synthetic
    wavelength (:func:`~tiwfs.optics.retrieval.two_wavelength.two_wavelength_estimate`).

    The map returned is, on each segment, the two-wavelength piston plus the ``lambda_1``
    map's wrapped residual about the segment's circular-median phase; pixels of the
    ``lambda_1`` mask outside every segment (none with hard edges) are NaN.  Segmented pupils
    only.
    """

    name: str = "tiwfs two-wavelength"
    segments_only: bool = True
    simulate: Callable = simulate_frames

    def measure(
        self, case: ComparisonCase, photons: float, rng: np.random.Generator
    ) -> SensorResult:
        """Half the photons at each wavelength; the pistons relative to segment 0."""
        if case.segments is None:
            raise ValueError(f"{self.name} needs a segmented pupil; case {case.name} has none")
        wavelengths = (case.wavelength, SECOND_WAVELENGTH_RATIO * case.wavelength)
        simulated = [self.simulate(case, lam, photons / 2, None, rng) for lam in wavelengths]
        retrievers = [
            Retriever.for_frame(frames[0], support=case.aperture, unwrap="none")
            for frames, _ in simulated
        ]
        received = sum(photons for _, photons in simulated)
        pixels = sum(frames[0].data.size for frames, _ in simulated)
        erode = reference_diameter(case) / 2 + case.grid.pixel
        start = time.perf_counter()
        try:
            first, second = (
                r.retrieve(frames[0]) for r, (frames, _) in zip(retrievers, simulated, strict=True)
            )
        except ValueError as error:
            return SensorResult(None, pixels, received, time.perf_counter() - start, str(error))
        estimate = two_wavelength_estimate(first, second, case.segments, erode=erode)
        # Each segment: its wrapped residual about its circular-median phase, on top of the
        # two-wavelength piston (relative to segment 0, as the estimate is).
        labels = segment_labels(first, case.segments)
        phases = segment_phases(first, case.segments)
        measured = 2 * math.pi * first.wfe / first.wavelength
        wfe = np.full(first.wfe.shape, np.nan)
        for k, piston in enumerate(estimate.pistons):
            inside = labels == k
            residual = wrap_phase(measured[inside] - phases[k])
            wfe[inside] = piston + residual * first.wavelength / (2 * math.pi)
        seconds = time.perf_counter() - start
        untrusted = int(np.count_nonzero(~estimate.trusted))
        note = f"lambda_2 = {wavelengths[1] * 1e6:.3g} um; {untrusted} segment(s) not trusted"
        phase = on_case_grid(replace(first, wfe=wfe), case)
        return SensorResult(phase, pixels, received, seconds, None, note)


def tiwfs_sensors() -> list:
    """The four tiwfs rows, in table order."""
    return [
        TiwfsSensor("tiwfs plain"),
        TiwfsSensor("tiwfs deconvolved", "deconvolve"),
        TiwfsSensor("tiwfs phase-shifting", "phase-shift", tuple(FOUR_STEPS)),
        TwoWavelengthSensor(),
    ]
