"""The realignment's measurement: the wavefront sensor as ``tiwfs simulate`` + ``tiwfs
retrieve`` run it on a (misaligned) design, and the Zernike terms fitted to its map."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from tiwfs.configurations.compensators import compensate
from tiwfs.configurations.layout import Layout
from tiwfs.optics.propagation.forward import ForwardModel
from tiwfs.optics.pupil import zernike
from tiwfs.optics.pupil.grid import PupilGrid
from tiwfs.optics.pupil.sampling import Sampling
from tiwfs.optics.raytrace.paraxial import first_order
from tiwfs.optics.retrieval.retriever import Retrieval, Retriever

#: Noll terms nulled: focus and coma, what M2's motions make on axis to first order.
NULLED = (4, 7, 8)
#: Noll terms fitted to the retrieved map (fitted together: the obscured pupil's modes are
#: not orthogonal).
FITTED = tuple(range(1, 12))
#: The instrument's own actuators run before each frame.
BEFORE_FRAME = ("pointing", "delay")


@dataclass(frozen=True)
class Measurement:
    """One frame's retrieval and the Zernike terms fitted to it (metres, Noll ``FITTED``)."""

    retrieval: Retrieval
    terms: np.ndarray

    def nulled(self, js: Sequence[int] = NULLED) -> np.ndarray:
        """The terms of ``js``."""
        return np.array([self.terms[FITTED.index(j)] for j in js])


@dataclass(frozen=True)
class Sensor:
    """The wavefront sensor as ``tiwfs simulate`` + ``tiwfs retrieve`` run it on a design.

    Parameters
    ----------
    n : int
        Frame size.
    pupil_samples : float
        Pupil pixels across ``2R``.
    method : str
        Retrieval method (``plain`` or ``deconvolve``: one frame).
    """

    n: int = 512
    pupil_samples: float = 64.0
    method: str = "plain"

    def measure(self, layout: Layout) -> Measurement:
        """Re-point and re-zero ``layout`` (its actuators), make its frame, retrieve it from
        the frame alone and fit the Zernike terms over the retrieved mask."""
        layout = compensate(layout, BEFORE_FRAME)
        arms = layout.arms
        radius = arms.geometry.pupil_radius
        grid = PupilGrid.from_samples(self.n, 2 * radius, self.pupil_samples)
        focal = first_order(arms.main, arms.wavelength).efl
        sampling = Sampling.from_pupil_pixel(self.n, arms.wavelength, focal, grid.pixel)
        model = ForwardModel(sampling)
        frame = model.frames(arms.pupil(self.n, grid.pixel), None, None,
                             layout.telescope.support)[0]  # fmt: skip
        retrieval = Retriever.for_frame(frame, self.method).retrieve(frame)
        x, y = np.meshgrid(retrieval.x, retrieval.y)
        terms = zernike.fit(retrieval.wfe, retrieval.mask, x, y, radius, FITTED)
        return Measurement(retrieval, terms)


def residual_wfe(layout: Layout) -> float:
    """The traced main arm's RMS WFE, piston and tilt removed, metres (the truth)."""
    return float(layout.summary()["main"]["rms_wfe_tilt_removed"])
