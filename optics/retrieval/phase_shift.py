"""Phase-shifting weights: the frame combination whose OTF is the crossed lobe alone.

Henault, Opt. Commun. 2006, on Henault 2005 eq. 13.  A delay line adds a known piston phase
``delta_k`` to the reference arm, so frame ``k`` records the pupil field
``main + exp(i delta_k) ref``.  Its OTF, the correlation ``sum_s a(s + x) conj(a(s))``, is

    C_k = T0 + exp(-i delta_k) X + exp(+i delta_k) X~

with ``T0`` the main and reference autocorrelations (independent of ``delta_k``), ``X`` the
crossed lobe at ``-B`` (``main(s + x) conj(ref(s))``: the reference enters conjugated, hence
``exp(-i delta_k)``) and ``X~`` its 180-degree mirror at ``+B``.  The model is linear with the
same design matrix ``[1, exp(-i delta_k), exp(+i delta_k)]`` at every OTF pixel, so the
per-pixel least-squares estimate of ``X`` is the OTF of one complex combination of the frames,
``sum_k w_k I_k``, with ``w`` the X-row of the design matrix's pseudo-inverse.  ``T0`` and
``X~`` cancel, so only the two crossed lobes must stay apart: ``B > R + r`` instead of
``B > 3R + r``.  :class:`~tiwfs.optics.retrieval.lobe_sources.PhaseSteppedLobe` reads the lobe of a
phase-stepped set with these weights, for the ``"phase-shift"`` and
``"phase-shift-deconvolve"`` methods of :class:`~tiwfs.optics.retrieval.retriever.Retriever`.

In the simulation :meth:`ForwardModel.images(pupil, steps)
<tiwfs.optics.propagation.forward.ForwardModel.images>` lays a reference phase step ``delta`` on the
reference arm as the constant OPD ``delta * wavelength / (2 pi)`` (the same frame as
``two_arm_pupil(..., reference_opd=delta * wavelength / (2 pi))``): the reference field is
multiplied by ``exp(+i 2 pi opd / lambda)``.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

#: Four uniform reference-arm steps (radians), the default set of the phase-shift methods in
#: the tolerance criterion and the paper's table: condition number 1, the least noise for K = 4.
FOUR_STEPS = (0.0, math.pi / 2, math.pi, 3 * math.pi / 2)

#: Default limit on the design matrix condition number: the noise on ``X`` grows with it, and
#: uniform steps (0, 2 pi / K, ...) give exactly 1.
MAX_CONDITION = 100.0
# Singular values below this fraction of the largest one count as zero (rank deficiency).
_RANK_TOLERANCE = 1e-9


def design_matrix(steps: np.ndarray) -> np.ndarray:
    """Columns ``[1, exp(-i delta), exp(+i delta)]``: weights of ``T0``, ``X`` and ``X~``."""
    phasor = np.exp(-1j * steps)
    return np.stack([np.ones_like(phasor), phasor, phasor.conj()], axis=1)


def phase_shift_weights(
    steps: Sequence[float] | np.ndarray, max_condition: float = MAX_CONDITION
) -> np.ndarray:
    """Complex frame weights whose combined OTF is the crossed lobe ``X`` at ``-B``.

    Parameters
    ----------
    steps : sequence of float
        Known reference-arm phase steps ``delta_k`` of the frames, radians (at least 3, distinct
        modulo ``2 pi``).
    max_condition : float
        Largest accepted condition number of the design matrix
        ``[1, exp(-i delta_k), exp(+i delta_k)]``; it bounds the noise amplification.

    Returns
    -------
    ndarray of complex, shape (K,)
        The X-row of the design matrix's pseudo-inverse: ``sum w = 0``,
        ``sum w exp(-i delta) = 1`` and ``sum w exp(+i delta) = 0``.

    Raises
    ------
    ValueError
        If ``steps`` is not 1-D, holds fewer than 3 or non-finite values, is degenerate (rank
        < 3, e.g. equal steps modulo ``2 pi``) or its condition number exceeds ``max_condition``.
    """
    steps = np.asarray(steps, dtype=float)
    if steps.ndim != 1 or steps.size < 3:
        raise ValueError(
            f"steps must be a 1-D sequence of at least 3 phase steps, got shape {steps.shape}"
        )
    bad = np.flatnonzero(~np.isfinite(steps))
    if bad.size:
        raise ValueError(f"steps[{bad[0]}] = {float(steps[bad[0]])!r} is not finite")
    if not (np.isfinite(max_condition) and max_condition >= 1):
        raise ValueError(f"max_condition must be a finite number >= 1, got {max_condition!r}")
    matrix = design_matrix(steps)
    singular = np.linalg.svd(matrix, compute_uv=False)
    rank = int(np.sum(singular > _RANK_TOLERANCE * singular[0]))
    if rank < 3:
        raise ValueError(
            f"steps {np.round(steps, 6).tolist()} rad are degenerate: the design matrix "
            f"[1, exp(-i delta), exp(+i delta)] has rank {rank} < 3 (need at least 3 steps "
            "distinct modulo 2 pi)"
        )
    condition = float(singular[0] / singular[-1])
    if condition > max_condition:
        raise ValueError(
            f"steps {np.round(steps, 6).tolist()} rad give a design matrix condition number "
            f"{condition:.3g} > max_condition = {max_condition:g}: the steps are too close "
            "modulo 2 pi (spread them over the circle or raise max_condition)"
        )
    return np.linalg.pinv(matrix)[1]
