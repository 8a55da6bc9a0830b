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

    def frame(self, layout: Layout):
        """Re-point and re-zero ``layout`` (its actuators) and make its frame, as ``tiwfs
        simulate DESIGN.toml`` does (the forward model on the traced pupil)."""
        layout = compensate(layout, BEFORE_FRAME)
        arms = layout.arms
        grid = PupilGrid.from_samples(self.n, 2 * arms.geometry.pupil_radius, self.pupil_samples)
        focal = first_order(arms.main, arms.wavelength).efl
        sampling = Sampling.from_pupil_pixel(self.n, arms.wavelength, focal, grid.pixel)
        return ForwardModel(sampling).frames(arms.pupil(self.n, grid.pixel), None, None,
                                             layout.telescope.support)[0]  # fmt: skip

    def measure(self, layout: Layout) -> Measurement:
        """The frame of ``layout`` (:meth:`frame`) retrieved from the frame alone, and the
        Zernike terms fitted over the retrieved mask."""
        frame = self.frame(layout)
        retrieval = Retriever.for_frame(frame, self.method).retrieve(frame)
        x, y = np.meshgrid(retrieval.x, retrieval.y)
        radius = layout.arms.geometry.pupil_radius
        terms = zernike.fit(retrieval.wfe, retrieval.mask, x, y, radius, FITTED)
        return Measurement(retrieval, terms)

    def sharpness(self, layout: Layout) -> float:
        """The frame's sharpness ``sum(I^2) / sum(I)^2``: what an autofocus maximises, from
        the frame alone (largest where the light is most concentrated)."""
        image = np.asarray(self.frame(layout).data, dtype=float)
        return float(np.sum(image**2) / np.sum(image) ** 2)


def autofocus(sensor: Sensor, layout: Layout, span: float, steps: int = 25) -> float:
    """The detector position (the layout's ``focus``, metres) where the frame is sharpest,
    from frames alone: a scan of ``steps`` positions over ``+-span`` about the layout's own
    ``focus``, then a golden-section search between the best one's neighbours.

    This is the coarse stage of the measurement: far out of focus the light of the main arm
    spreads beyond the frame and its phase beyond what the pupil samples resolve, and the
    retrieval reads a fraction of the defocus (measured over true focus 0.6 at 5x the
    shipped misalignment, -0.06 at 10x); at the sharpest focus it reads the rest, and the
    detector's known position carries the defocus it took out.
    """
    start = layout.dof("focus")
    positions = start + np.linspace(-span, span, steps)
    scores = [sensor.sharpness(layout.perturbed(focus=float(z))) for z in positions]
    best = int(np.argmax(scores))
    low, high = positions[max(best - 1, 0)], positions[min(best + 1, steps - 1)]
    ratio = (np.sqrt(5) - 1) / 2
    # Golden-section search on (low, high) down to 1e-2 of the scan step: the fine
    # measurement that follows reads what is left, this only has to bring it in range.
    tolerance = 1e-2 * (2 * span / (steps - 1)) if steps > 1 else 0.0
    a, b = low + (1 - ratio) * (high - low), low + ratio * (high - low)
    fa, fb = (sensor.sharpness(layout.perturbed(focus=float(z))) for z in (a, b))
    while high - low > tolerance:
        if fa >= fb:
            high, b, fb = b, a, fa
            a = low + (1 - ratio) * (high - low)
            fa = sensor.sharpness(layout.perturbed(focus=float(a)))
        else:
            low, a, fa = a, b, fb
            b = low + ratio * (high - low)
            fb = sensor.sharpness(layout.perturbed(focus=float(b)))
    return float((low + high) / 2)


def residual_wfe(layout: Layout) -> float:
    """The traced main arm's RMS WFE, piston and tilt removed, metres (the truth)."""
    return float(layout.summary()["main"]["rms_wfe_tilt_removed"])
