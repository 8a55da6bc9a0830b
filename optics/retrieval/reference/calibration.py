"""Calibrate the reference arm from a frame: centre, radius and tilt that make eq. 15 fit.

The deconvolution (:class:`~tiwfs.optics.retrieval.deconvolution.DeconvolutionSolver`) models the
crossed lobe as the main pupil field convolved with the reference aperture.  A reference a fraction
of a pixel off, a percent too large or tilted by a twentieth of a wave breaks that model
(docs/methods.md).  Because the main field is confined to its known support, only the true
reference lets the model fit the lobe exactly, so its parameters are those that minimise the
deconvolution's residual ``A U - L``.

With the reference sampled as exact pixel-area fractions (``oversample="exact"``,
:func:`tiwfs.optics.pupil.apertures.disk_pixel_fraction`) the residual is a smooth function of the
centre, radius and tilt, nearly linear near the truth, and Gauss-Newton steps with a
central-difference Jacobian converge in a few tens of solves.  Sub-pixel sampling makes the
kernel piecewise constant in its centre and radius, which stalls any such search.  This is a
calibration: run it once on a bright frame, then retrieve with the result.
:func:`estimate_reference_tilt` fits the tilt alone, with the centre and radius nominal.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, replace

import numpy as np
from scipy.optimize import minimize

from tiwfs.optics.io.frame import Frame
from tiwfs.optics.pupil.apertures import Aperture, CircularPupil
from tiwfs.optics.pupil.sampling import Geometry
from tiwfs.optics.retrieval.deconvolution import DeconvolutionSolver
from tiwfs.optics.retrieval.retriever import Retriever

#: Largest centre offset (pixels) and radius change (fraction) the search may reach.
MAX_OFFSET_PIXELS = 1.5
MAX_RADIUS_CHANGE = 0.1
#: Central-difference step in the scaled unknowns (0.05 pixel, 0.05 %, 1/80 wave of tilt).
DIFFERENCE_STEP = 0.05


@dataclass(frozen=True)
class ReferenceCalibration:
    """Result of :func:`calibrate_reference`.

    Attributes
    ----------
    geometry : Geometry
        The frame's geometry with the fitted baseline vector and reference radius.
    reference_tilt : tuple of float
        Fitted reference-arm OPD slopes ``(dOPD/dx, dOPD/dy)`` in m/m.
    misfit, initial_misfit : float
        Relative residual ``||A U - L|| / ||L||`` with the fitted and the nominal reference.
    evaluations : int
        Residual evaluations (each one deconvolution).
    """

    geometry: Geometry
    reference_tilt: tuple[float, float]
    misfit: float
    initial_misfit: float
    evaluations: int

    def retriever(self, frame: Frame, **settings) -> Retriever:
        """A ``"deconvolve"`` retriever for ``frame`` with the calibrated reference;
        ``settings`` are further :class:`~tiwfs.optics.retrieval.options.RetrievalOptions`
        fields."""
        return Retriever(
            self.geometry,
            frame.sampling,
            "deconvolve",
            optical_axis=frame.optical_axis,
            reference_tilt=self.reference_tilt,
            oversample="exact",
            **settings,
        )


def calibrate_reference(
    frame: Frame, support: Aperture | None = None, max_steps: int = 8
) -> ReferenceCalibration:
    """Fit the reference centre, radius and tilt to one bright frame.

    Parameters
    ----------
    frame : Frame
        The frame and its nominal geometry.  Noise raises the misfit floor and the scatter
        of the fitted parameters.
    support : Aperture, optional
        Known main pupil support, as for the retriever.
    max_steps : int
        Most Gauss-Newton steps (each costs eleven deconvolutions).

    Returns
    -------
    ReferenceCalibration
        Centre offsets bounded to ``MAX_OFFSET_PIXELS`` and radius changes to
        ``MAX_RADIUS_CHANGE`` (the kernel box leaves room for no more).
    """
    nominal, sampling = frame.geometry, frame.sampling
    pixel, r = sampling.pupil_pixel, nominal.reference_radius
    bx, by = nominal.baseline_vector
    retriever = Retriever.for_frame(
        frame,
        "deconvolve",
        support=support,
        oversample="exact",
        regularization=0.0,
        # A fixed iteration count (the tolerance is never met in single precision) makes the
        # residual the same smooth function of the parameters at every evaluation; a
        # tolerance-stopped solve made it jitter by more than the finite differences probe.
        tolerance=1e-12,
        max_iterations=150,
        kernel_margin=MAX_OFFSET_PIXELS + MAX_RADIUS_CHANGE * r / pixel + 1,
        self_calibration=False,  # this fit replaces the solver's own
    )
    solver, lobe = retriever.solver, retriever.lobe(frame)
    # Unknowns of order one: offsets in pixels, radius in percent, tilts in units of a quarter
    # wave across the reference radius.
    tilt_unit = sampling.wavelength / (4 * r)

    def unpack(p: np.ndarray) -> tuple[CircularPupil, tuple[float, float]]:
        reference = CircularPupil(
            r * (1 + 0.01 * p[2]), center=(bx + p[0] * pixel, by + p[1] * pixel)
        )
        return reference, (p[3] * tilt_unit, p[4] * tilt_unit)

    def residual(p: np.ndarray) -> np.ndarray:
        reference, tilt = unpack(p)
        misfit = solver.with_reference(reference).data_residual(lobe, tilt).ravel()
        return np.concatenate([misfit.real, misfit.imag])

    limits = np.array([MAX_OFFSET_PIXELS, MAX_OFFSET_PIXELS, 100 * MAX_RADIUS_CHANGE, 4, 4])
    params, misfit, initial, evaluations = _gauss_newton(residual, limits, max_steps)
    reference, tilt = unpack(params)
    x, y = reference.center
    geometry = replace(
        nominal,
        baseline=float(np.hypot(x, y)),
        baseline_angle=float(np.arctan2(y, x)),
        reference_radius=reference.radius,
    )
    return ReferenceCalibration(geometry, tilt, misfit, initial, evaluations)


def _gauss_newton(
    residual: Callable[[np.ndarray], np.ndarray], limits: np.ndarray, max_steps: int
) -> tuple[np.ndarray, float, float, int]:
    """Minimise ``||residual(p)||`` from ``p = 0`` within ``|p| <= limits``.

    Gauss-Newton with central differences: the residual is close to linear in the
    parameters, so a handful of steps converge (scipy's least_squares stalled here, its
    one-sided differences swamped by single-precision jitter).

    Returns
    -------
    tuple
        The parameters, the final and the initial ``||residual||`` and the evaluations.
    """
    size = limits.size
    params = np.zeros(size)
    current = residual(params)
    initial = misfit = float(np.linalg.norm(current))
    evaluations = 1
    for _ in range(max_steps):
        jacobian = np.stack(
            [
                (residual(params + step) - residual(params - step)) / (2 * DIFFERENCE_STEP)
                for step in DIFFERENCE_STEP * np.eye(size)
            ],
            axis=1,
        )
        evaluations += 2 * size
        update = np.linalg.lstsq(jacobian, -current, rcond=None)[0]
        trial = np.clip(params + update, -limits, limits)
        candidate = residual(trial)
        evaluations += 1
        if np.linalg.norm(candidate) >= misfit:
            break
        params, current, misfit = trial, candidate, float(np.linalg.norm(candidate))
        if np.abs(update).max() < 1e-3:
            break
    return params, misfit, initial, evaluations


def estimate_reference_tilt(retriever: Retriever, frame: Frame | np.ndarray) -> tuple[float, float]:
    """Reference-arm OPD slopes (m/m) that make eq. 15 fit a frame best (a calibration).

    Each trial is a full deconvolution, so this costs tens of solves: run it once on a
    calibration frame and pass the result as ``reference_tilt``.

    Parameters
    ----------
    retriever : Retriever
        A deconvolving retriever (method ``"deconvolve"`` or ``"phase-shift-deconvolve"``)
        with the nominal reference (``self_calibration=False``: a self-calibrated kernel
        absorbs part of the tilt's misfit into its centre and radius).
    frame : Frame or ndarray
        What the retriever reads: one frame, or a phase-stepped set.

    Raises
    ------
    ValueError
        If the retriever does not deconvolve.
    """
    solver = retriever.solver
    if not isinstance(solver, DeconvolutionSolver):
        raise ValueError(
            f"the reference tilt is fitted by the deconvolution: retriever.method must be "
            f"'deconvolve' or 'phase-shift-deconvolve', got {retriever.method!r}"
        )
    lobe = retriever.lobe(frame)
    # A slope of lambda / (4 r) puts a quarter wave of tilt across the reference radius.
    scale = retriever.sampling.wavelength / (4 * retriever.geometry.reference_radius)
    result = minimize(
        lambda v: solver.data_misfit(lobe, (v[0] * scale, v[1] * scale)),
        x0=np.zeros(2),
        method="Nelder-Mead",
        options={
            "xatol": 1e-4,
            "fatol": 1e-12,
            "initial_simplex": [[0, 0], [0.5, 0], [0, 0.5]],
        },
    )
    return (float(result.x[0] * scale), float(result.x[1] * scale))
