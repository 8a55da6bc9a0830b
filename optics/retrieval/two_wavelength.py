"""Segment pistons beyond half a wave from two retrievals at two wavelengths.

A wrapped phase tells a segment's piston only modulo one wavelength, and no spatial unwrapper
can do better on a segmented mirror: the segments are separate regions of the map (or the
step between them exceeds half a wave), so each is ambiguous by its own whole number of
waves.  Henault 2005 (section 4, "Maximal wavefront amplitude") proposes a longer reference
wavelength; the two-wavelength (synthetic wavelength) method gets the same range without
losing the precision of the short one:

1. Retrieve the WFE at ``lambda_1`` and ``lambda_2``.  The OTF pixel ``lambda F / (n p)``
   scales with the wavelength while the detector pitch ``p`` is fixed, so the two maps live
   on different pupil grids; everything here works per segment, in metres, on each map's
   own grid.
2. Per segment, take the robust (circular median) phase ``phi_k`` of the interior pixels, away
   from the edges where the lobe mixes neighbouring segments, relative to a reference
   segment.
3. The phase difference beats at the synthetic wavelength
   ``Lambda = lambda_1 lambda_2 / |lambda_1 - lambda_2|``:
   ``p_synth = Lambda / (2 pi) wrap(phi_1 - phi_2)`` is unambiguous within ``+-Lambda / 2``.
4. Fringe-order resolution back to the precision of ``lambda_1``:
   ``p = p_1 + lambda_1 round((p_synth - p_1) / lambda_1)`` with ``p_1 = lambda_1 phi_1 / (2 pi)``.

Step 4 picks the right order only while the error of ``p_synth`` stays below ``lambda_1 / 2``.
That error is the phase errors amplified by ``Lambda / lambda``:
``dp_synth = Lambda (e_1 / lambda_1 - e_2 / lambda_2)`` for WFE errors ``e_k`` (m), so with
``Lambda = 11 lambda_1`` a per-wavelength error of ``lambda / 30`` already uses half the
margin.  A piston beyond ``+-Lambda / 2`` aliases: both wrapped phases repeat when the piston
moves by ``Lambda`` (exactly, when ``Lambda`` is a whole number of both wavelengths, as for
1.0 and 1.1 um), so the data cannot tell and it comes back shifted by a multiple of ``Lambda``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np

from tiwfs.optics.pupil.apertures import HexSegmentedPupil
from tiwfs.optics.retrieval.retriever import Retrieval
from tiwfs.optics.retrieval.unwrap import wrap_phase

TWO_PI = 2.0 * np.pi


def _circular_median(phase: np.ndarray) -> float:
    """Median of wrapped phases, taken about their circular mean.

    A plain median fails when the values straddle the +-pi cut; centring them on the
    circular mean first moves the cut to the far side of the distribution.
    """
    centre = float(np.angle(np.exp(1j * phase).sum()))
    return float(wrap_phase(centre + np.median(wrap_phase(phase - centre))))


def synthetic_wavelength(wavelength_1: float, wavelength_2: float) -> float:
    """``Lambda = lambda_1 lambda_2 / |lambda_1 - lambda_2|`` (m) of two different wavelengths."""
    for name, value in (("wavelength_1", wavelength_1), ("wavelength_2", wavelength_2)):
        if not (np.isfinite(value) and value > 0):
            raise ValueError(f"{name} must be a finite positive number, got {value!r}")
    if math.isclose(wavelength_1, wavelength_2, rel_tol=1e-9, abs_tol=0.0):
        raise ValueError(
            f"wavelengths must differ: wavelength_1 = {wavelength_1:g} m and wavelength_2 = "
            f"{wavelength_2:g} m differ by less than 1e-9 relative (the synthetic wavelength "
            "would be infinite)"
        )
    return wavelength_1 * wavelength_2 / abs(wavelength_1 - wavelength_2)


def segment_labels(
    retrieval: Retrieval, pupil: HexSegmentedPupil, erode: float = 0.0
) -> np.ndarray:
    """Segment number of each map pixel kept for the segment phases, -1 elsewhere.

    Parameters
    ----------
    retrieval : Retrieval
        A retrieved map; its own ``x, y`` grid is used.
    pupil : HexSegmentedPupil
        The segmented pupil it was retrieved with (``support=pupil``), centred on the origin
        of the map coordinates.
    erode : float
        Distance (m) from each segment's edges within which pixels are dropped.  The plain
        lobe is the field convolved with the reference disk, so pixels within ``r`` of an
        edge mix two segments (or a segment and a gap): ``r`` plus about a pixel is a good
        value.  Must lie in ``[0, flat_to_flat / 2)``.

    Raises
    ------
    ValueError
        If ``erode`` is out of range, if some pupil pixel lies outside the retrieval mask (the
        map was retrieved with another pupil, size or centre) or if a segment keeps no pixel.
    """
    half = pupil.flat_to_flat / 2
    if not (np.isfinite(erode) and 0 <= erode < half):
        raise ValueError(f"erode must lie in [0, flat_to_flat / 2 = {half:g} m), got {erode!r} m")
    x, y = retrieval.x[None, :], retrieval.y[:, None]
    if retrieval.mask.shape != (y.size, x.size):
        raise ValueError(
            f"retrieval mask shape {retrieval.mask.shape} does not match its grid "
            f"{(y.size, x.size)}"
        )
    labels = pupil.labels(x, y)
    outside = int(((labels >= 0) & ~retrieval.mask).sum())
    if outside:
        raise ValueError(
            f"{outside} pixel(s) of the pupil's segments lie outside the retrieval mask (limit "
            "0): the map was not retrieved with this pupil (pass support=pupil to the "
            "Retriever, with the same rings, size, gap and centre)"
        )
    # Shrinking the hexagons while widening the gap keeps the pitch, hence the centres.
    core = replace(pupil, flat_to_flat=pupil.flat_to_flat - 2 * erode, gap=pupil.gap + 2 * erode)
    kept = np.where(retrieval.mask, core.labels(x, y), -1)
    counts = np.bincount(kept[kept >= 0], minlength=len(pupil.centres))
    empty = np.flatnonzero(counts == 0)
    if empty.size:
        raise ValueError(
            f"segment(s) {empty.tolist()} keep no pixel of the {retrieval.pixel:g} m map after "
            f"erode = {erode:g} m (limit flat_to_flat / 2 = {half:g} m): erode less or sample "
            "the pupil finer"
        )
    return kept


def segment_phases(
    retrieval: Retrieval, pupil: HexSegmentedPupil, erode: float = 0.0
) -> np.ndarray:
    """Per-segment wrapped phase (rad), the circular median over each segment's interior.

    The phase is ``2 pi wfe / lambda`` of the retrieval, which is congruent with the lobe
    phase whatever unwrapping was applied (the unwrappers only add whole waves), so the
    result does not depend on the unwrapper.  It is absolute on the map's piston-free scale:
    compare segments with each other, not across retrievals.  ``lambda phase / (2 pi)`` is
    the piston in metres modulo ``lambda``.

    Parameters
    ----------
    retrieval, pupil, erode
        See :func:`segment_labels`.

    Returns
    -------
    ndarray, shape (segments,)
        Phases in ``(-pi, pi]``, numbered as ``pupil.centres``.
    """
    labels = segment_labels(retrieval, pupil, erode)
    phase = TWO_PI * retrieval.wfe / retrieval.wavelength
    return np.array(
        [_circular_median(wrap_phase(phase[labels == k])) for k in range(len(pupil.centres))]
    )


@dataclass(frozen=True)
class TwoWavelengthPistons:
    """Segment pistons from two wavelengths, relative to a reference segment.

    Attributes
    ----------
    pistons : ndarray
        Pistons (m OPD) at the precision of ``wavelength``, unambiguous within
        ``+-synthetic_wavelength / 2``; the reference segment's is 0.
    synthetic : ndarray
        Synthetic-wavelength estimates ``p_synth`` (m), in ``(-Lambda / 2, Lambda / 2]``.
    single : ndarray
        Single-wavelength pistons ``p_1`` (m), modulo ``wavelength``, in ``(-lambda / 2,
        lambda / 2]``.
    order : ndarray of int
        Fringe order ``k``: ``pistons = single + k wavelength``.
    residual : ndarray
        ``(p_synth - p_1) / lambda_1 - k`` in waves, in ``[-1/2, 1/2]``: the synthetic
        estimate's error if the order is right.  Near +-1/2 the order is a coin toss.
    trusted : ndarray of bool
        False where ``|residual| > 1/2 - margin`` (order uncertain) or ``|p_synth| >
        Lambda / 2 - margin lambda_1`` (the piston may lie past the alias edge).
    synthetic_wavelength : float
        ``Lambda`` (m).
    wavelength : float
        ``lambda_1`` (m), the wavelength whose precision the pistons have.
    reference_segment : int
        Index (into ``pupil.centres``) of the segment the pistons are relative to.
    """

    pistons: np.ndarray
    synthetic: np.ndarray
    single: np.ndarray
    order: np.ndarray
    residual: np.ndarray
    trusted: np.ndarray
    synthetic_wavelength: float
    wavelength: float
    reference_segment: int


def _checked_synthetic_wavelength(
    lambda_1: float,
    lambda_2: float,
    count: int,
    reference_segment: int,
    max_piston: float | None,
    margin: float,
) -> float:
    """The synthetic wavelength of :func:`two_wavelength_estimate`, once its settings are
    checked against it (``count`` segments); ``ValueError`` names one out of range."""
    synthetic_wl = synthetic_wavelength(lambda_1, lambda_2)
    if max_piston is not None and not (np.isfinite(max_piston) and max_piston < synthetic_wl / 2):
        raise ValueError(
            f"max_piston = {max_piston!r} m must be below Lambda / 2 = {synthetic_wl / 2:g} m "
            f"(lambda_1 = {lambda_1:g} m, lambda_2 = {lambda_2:g} m): pick wavelengths closer "
            "together"
        )
    if not (isinstance(reference_segment, (int, np.integer)) and 0 <= reference_segment < count):
        raise ValueError(
            f"reference_segment must be an integer in [0, {count}), got {reference_segment!r}"
        )
    if not (np.isfinite(margin) and 0 <= margin < 0.5):
        raise ValueError(f"margin must lie in [0, 0.5) waves, got {margin!r}")
    return synthetic_wl


def two_wavelength_estimate(
    retrieval_1: Retrieval,
    retrieval_2: Retrieval,
    pupil: HexSegmentedPupil,
    reference_segment: int = 0,
    erode: float = 0.0,
    max_piston: float | None = None,
    margin: float = 0.25,
) -> TwoWavelengthPistons:
    """Segment pistons from retrievals at two wavelengths (synthetic-wavelength method).

    Parameters
    ----------
    retrieval_1, retrieval_2 : Retrieval
        Maps of the same segmented pupil at two different wavelengths, each on its own grid.
        The pistons get the precision of ``retrieval_1``'s wavelength.
    pupil : HexSegmentedPupil
        The pupil both were retrieved with (``support=pupil``).
    reference_segment : int
        Segment the pistons are relative to (index into ``pupil.centres``): 0 is the central
        segment, or the first segment of the first ring when ``include_centre=False``.
    erode : float
        Edge margin (m) of the segment interiors, see :func:`segment_labels`.
    max_piston : float, optional
        Largest ``|piston - reference piston|`` (m) the caller expects; checked against the
        unambiguous range ``Lambda / 2``.
    margin : float
        Trust margin in waves of ``lambda_1``, in ``[0, 1/2)``, see
        :attr:`TwoWavelengthPistons.trusted`.

    Returns
    -------
    TwoWavelengthPistons

    Raises
    ------
    ValueError
        If the wavelengths are (nearly) equal, ``max_piston >= Lambda / 2``, the reference
        segment or margin is out of range, or a map does not match the pupil.
    """
    lambda_1, lambda_2 = retrieval_1.wavelength, retrieval_2.wavelength
    synthetic_wl = _checked_synthetic_wavelength(
        lambda_1, lambda_2, len(pupil.centres), reference_segment, max_piston, margin
    )
    # Relative to the reference segment, which also cancels each map's own piston removal.
    phases = []
    for retrieval in (retrieval_1, retrieval_2):
        phase = segment_phases(retrieval, pupil, erode)
        phases.append(wrap_phase(phase - phase[reference_segment]))
    # phi_1 - phi_2 = 2 pi p (1 / lambda_1 - 1 / lambda_2): its sign follows lambda_2 - lambda_1.
    sign = math.copysign(1.0, lambda_2 - lambda_1)
    synthetic = sign * synthetic_wl / TWO_PI * wrap_phase(phases[0] - phases[1])
    single = lambda_1 / TWO_PI * phases[0]
    waves = (synthetic - single) / lambda_1
    order = np.round(waves).astype(int)
    residual = waves - order
    trusted = (np.abs(residual) <= 0.5 - margin) & (
        np.abs(synthetic) <= synthetic_wl / 2 - margin * lambda_1
    )
    return TwoWavelengthPistons(
        pistons=single + order * lambda_1,
        synthetic=synthetic,
        single=single,
        order=order,
        residual=residual,
        trusted=trusted,
        synthetic_wavelength=synthetic_wl,
        wavelength=lambda_1,
        reference_segment=int(reference_segment),
    )
