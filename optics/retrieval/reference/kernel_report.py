"""What the deconvolution's self-calibration found
(:mod:`~tiwfs.optics.retrieval.reference.kernel_fit`), as a
:class:`~tiwfs.optics.retrieval.retriever.Retrieval` and ``tiwfs retrieve --json`` report it: the
fitted reference against the header's, the misfits, the cost, and what to tell the user where
they differ (naming the FITS cards).
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass

import numpy as np

#: A fit that moves the centre further than this (pupil pixels) has the retriever read the
#: lobe again at the fitted baseline: the lobe's cut keeps 2 pixels beyond R + r.
FOLLOW_SHIFT_PIXELS = 0.5
#: Fitted centre and radius changes from the header's beyond which the retrieval warns,
#: naming the cards (well above the fits' scatter on noiseless frames, 0.002 pixel and 0.1 %,
#: and at 1e9 photons, 0.02 pixel and 0.1 %).
HEADER_SHIFT_PIXELS = 0.5
HEADER_RADIUS_PERCENT = 2.0
#: Largest centre offset (pupil pixels) and radius change (percent) a fit may reach; the
#: solver's kernel box has room for them (:data:`FIT_MARGIN`).
MAX_SHIFT_PIXELS = 4.0
MAX_RADIUS_PERCENT = 20.0


@dataclass(frozen=True)
class KernelParameters:
    """Offsets of the fitted reference from the header's (module docstring)."""

    shift_x: float = 0.0
    shift_y: float = 0.0
    radius_percent: float = 0.0
    edge_variance: float = 0.0

    def vector(self, count: int) -> np.ndarray:
        """The first ``count`` offsets as an array (the fit's unknowns)."""
        return np.array(list(asdict(self).values())[:count], dtype=float)

    @classmethod
    def from_vector(cls, values: np.ndarray) -> KernelParameters:
        """The offsets from an array (missing trailing ones zero)."""
        return cls(*(float(v) for v in values))


@dataclass(frozen=True)
class KernelFit:
    """What :func:`fit_kernel` found: the frame's reference kernel, and how well it fits.

    Attributes
    ----------
    sampling : str
        The model fitted (``"exact"`` or ``"band"``).
    parameters, uncertainty : KernelParameters
        The fitted offsets from the kernel the fit started from (the header's, or the
        baseline a first fit found, where the retriever read the lobe again there) and
        their errors: for the radius and edge, one sigma from the Gauss-Newton normal
        matrix and the residual's variance (model error included); for the centre, the
        offset of the field's footprint left.
    center : tuple of float
        The fitted reference centre ``(x, y)`` (m) relative to the main pupil centre: the
        fitted baseline vector.
    radius : float
        The fitted reference radius (m).
    nominal_center, nominal_radius
        The header's.
    pixel : float
        The pupil pixel (m).
    misfit, initial_misfit : float
        Relative data residuals ``||A U - L|| / ||L||`` with the fitted and the header's
        kernel.
    steps, solves : int
        Gauss-Newton steps and PCG solves the fit took.
    seconds : float
        Its wall time.
    on_bound : tuple of str
        The parameters that ended on a bound (empty for a fit inside them).
    """

    sampling: str
    parameters: KernelParameters
    uncertainty: KernelParameters
    center: tuple[float, float]
    radius: float
    nominal_center: tuple[float, float]
    nominal_radius: float
    pixel: float
    misfit: float
    initial_misfit: float
    steps: int
    solves: int
    seconds: float
    on_bound: tuple[str, ...] = ()

    @property
    def baseline(self) -> float:
        """The fitted baseline length (m)."""
        return float(math.hypot(*self.center))

    @property
    def baseline_angle(self) -> float:
        """The fitted baseline angle (rad)."""
        return float(math.atan2(self.center[1], self.center[0]))

    @property
    def shift_pixels(self) -> float:
        """How far (pupil pixels) the fit moved the centre from where it started."""
        return float(math.hypot(self.parameters.shift_x, self.parameters.shift_y))

    def header_note(self) -> str | None:
        """What the fit changed of the header's geometry, naming the cards (``None`` where
        the fitted centre lies within :data:`HEADER_SHIFT_PIXELS` and the radius within
        :data:`HEADER_RADIUS_PERCENT` of the header's)."""
        moved = math.hypot(
            self.center[0] - self.nominal_center[0], self.center[1] - self.nominal_center[1]
        )
        resized = 100 * (self.radius / self.nominal_radius - 1)
        notes = []
        if moved > HEADER_SHIFT_PIXELS * self.pixel:
            notes.append(
                f"BASELINE / BASEANGL: header {math.hypot(*self.nominal_center):.6g} m at "
                f"{math.degrees(math.atan2(self.nominal_center[1], self.nominal_center[0])):.4g}"
                f" deg, fitted {self.baseline:.6g} m at {math.degrees(self.baseline_angle):.4g}"
                f" deg ({moved / self.pixel:.2f} pupil pixels)"
            )
        if abs(resized) > HEADER_RADIUS_PERCENT:
            notes.append(
                f"REFDIAM: header {2 * self.nominal_radius:.6g} m, fitted {2 * self.radius:.6g}"
                f" m ({resized:+.2f} %)"
            )
        if not notes:
            return None
        return (
            "the reference kernel fitted to the frame does not match its header; the map uses"
            " the fitted values: " + "; ".join(notes)
        )

    def untrusted_note(self) -> str | None:
        """What a fit that was not kept (it did not explain the frame) says of the header:
        its bound, naming the card, or where it found the reference elsewhere, the cards
        (the map then uses the kernel the fit started from)."""
        if self.refusal() is not None:
            # A header further off than the fit reaches, or a frame no disk kernel fits
            # (e.g. overlapping lobes).
            return f"{self.refusal()}, or no disk kernel fits this frame; the fit was not kept"
        note = self.header_note()
        if note is None:
            return None
        return (
            note.replace("; the map uses the fitted values", "")
            + "; the fit does not explain the frame within the solver's fit_trust and was not"
            " kept"
        )

    def refusal(self) -> str | None:
        """Why the frame's header cannot be followed (a fit on a bound), naming the card."""
        if not self.on_bound:
            return None
        cards = {
            "shift_x": "BASELINE / BASEANGL",
            "shift_y": "BASELINE / BASEANGL",
            "radius_percent": "REFDIAM",
        }
        names = sorted({cards[name] for name in self.on_bound})
        return (
            "the reference kernel fitted to the frame ends on its bound "
            f"({', '.join(self.on_bound)}: centre within {MAX_SHIFT_PIXELS:g} pupil pixels, "
            f"radius within {MAX_RADIUS_PERCENT:g} %): the header's {' and '.join(names)} "
            f"(baseline {math.hypot(*self.nominal_center):.6g} m, reference radius "
            f"{self.nominal_radius:.6g} m) is further from the frame than the solver follows "
            f"(the fit stopped at baseline {self.baseline:.6g} m, reference radius "
            f"{self.radius:.6g} m)"
        )

    def cards(self) -> dict[str, tuple[float, str]]:
        """The FITS map header's record of the fitted reference (name -> (value, comment),
        docs/conventions.md §8): the cards of the frame header it replaces, fitted."""
        return {
            "FITBASE": (self.baseline, "[m] fitted baseline (header: BASELINE)"),
            "FITBANGL": (math.degrees(self.baseline_angle), "[deg] fitted baseline angle"),
            "FITREFD": (2 * self.radius, "[m] fitted reference diameter (header: REFDIAM)"),
            "FITEDGE": (self.parameters.edge_variance, "[pix^2] fitted edge softening"),
        }

    def as_dict(self) -> dict:
        """JSON-ready values (SI units, the offsets in pixels and percent)."""
        return {
            "sampling": self.sampling,
            "baseline_m": self.baseline,
            "baseline_angle_rad": self.baseline_angle,
            "reference_radius_m": self.radius,
            "nominal_baseline_m": float(math.hypot(*self.nominal_center)),
            "nominal_reference_radius_m": self.nominal_radius,
            "header_note": self.header_note(),
            "parameters": asdict(self.parameters),
            "uncertainty": asdict(self.uncertainty),
            "misfit": self.misfit,
            "initial_misfit": self.initial_misfit,
            "steps": self.steps,
            "solves": self.solves,
            "seconds": self.seconds,
            "on_bound": list(self.on_bound),
        }
