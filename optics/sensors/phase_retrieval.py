r"""Focal-plane phase retrieval with a known pupil: error reduction and phase diversity.

Both fit the pupil phase ``phi`` (radians, one unknown per support pixel) to measured images,
by the amplitude misfit

.. math:: L(\phi) = \frac{\sum_j \| |F_j| - M_j \|^2}{\sum_j \|M_j\|^2},
   \qquad F_j = \mathcal{F}\{A\,e^{i(\phi + \delta_j)}\},

``M_j`` the square root of frame ``j`` scaled to the model's flux ``sum(A^2)`` and ``delta_j``
its known diversity phase.  The square root makes photon noise nearly uniform (the variance of
``sqrt`` of a Poisson count is about 1/4 whatever the count), so this misfit is close to the
maximum-likelihood one for shot noise.

* :func:`error_reduction` (Gerchberg-Saxton with the known pupil, Fienup 1982): one in-focus
  frame.  Each iteration replaces the focal modulus by the measured one and the pupil modulus
  by ``A``; it is a steepest-descent step on ``L``.  It cannot tell ``phi(x)`` from its twin
  ``-phi(-x)`` (both give the same in-focus image of a centro-symmetric pupil): the odd part of
  a wavefront is retrieved, the even part (defocus, astigmatism, spherical) only up to its
  sign, and from a flat start a purely even wavefront never leaves the real fields (the
  iteration stagnates).  Its output is wrapped and is unwrapped over the support.
* :func:`phase_diversity`: an in-focus and a defocused frame, ``L`` minimised by L-BFGS with
  its analytic gradient ``dL/dphi = 2 sum_j Im(conj(E_j) F^H[F_j - M_j F_j/|F_j|]) / norm``.
  The known defocus breaks the twin symmetry, so the sign of even aberrations is determined.

Each returns a :class:`FocalRetrieval` with the iterations run, the stopping rule met and the
compute time.  Nothing here simulates: the images come in as data (tests/test_dependencies.py).
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np

from tiwfs.optics.retrieval.unwrap import unwrap, wrap_phase
from tiwfs.optics.sensors.focal_plane import FocalPlane

#: Error reduction stops when an iteration lowers the misfit by less than this fraction.
STALL_TOLERANCE = 1e-7
#: ... or when the misfit itself falls below this (a noiseless frame fitted to rounding).
MISFIT_FLOOR = 1e-14
#: Step halvings of one L-BFGS line search before it gives up (a step of 1/1024 of the first).
LINE_SEARCH_HALVINGS = 10


@dataclass(frozen=True)
class FocalRetrieval:
    """A focal-plane retrieval.

    Attributes
    ----------
    phase : ndarray, shape (n, n)
        Retrieved wavefront, radians, piston-free over the support, NaN outside it.
    iterations : int
        Iterations run (error-reduction cycles, or L-BFGS iterations).
    converged : bool
        Whether the stopping rule was met before the iteration limit.
    stopping : str
        Which rule stopped it.
    misfit : float
        Final amplitude misfit ``L`` (module docstring).
    seconds : float
        Wall-clock compute time (s).
    """

    phase: np.ndarray
    iterations: int
    converged: bool
    stopping: str
    misfit: float
    seconds: float


def _check_inputs(
    plane: FocalPlane, images: Sequence[np.ndarray], amplitude: np.ndarray
) -> tuple[np.ndarray, list[np.ndarray]]:
    """``amplitude`` as float and each image's focal modulus scaled to ``sum(amplitude^2)``,
    in FFT order (:meth:`FocalPlane.forward_fft_order`, what the iterations compare with)."""
    amplitude = np.asarray(amplitude, dtype=float)
    if amplitude.shape != (plane.n, plane.n):
        raise ValueError(f"amplitude must be {plane.n} x {plane.n}, got {amplitude.shape}")
    if not (np.all(np.isfinite(amplitude)) and amplitude.min() >= 0 and amplitude.max() > 0):
        raise ValueError("amplitude must be finite, >= 0 and not all zero")
    flux = float(np.sum(amplitude**2))
    moduli = []
    for k, image in enumerate(images):
        image = np.asarray(image, dtype=float)
        if image.shape != (plane.size, plane.size):
            raise ValueError(
                f"image {k} must be {plane.size} x {plane.size} (the focal plane), got "
                f"{image.shape}"
            )
        if not np.all(np.isfinite(image)):
            raise ValueError(f"image {k} has non-finite pixels")
        # Read noise leaves small negative counts; the modulus of an intensity is >= 0.
        clipped = np.clip(image, 0.0, None)
        total = float(clipped.sum())
        if total <= 0:
            raise ValueError(f"image {k} has no positive signal")
        moduli.append(plane.to_fft_order(np.sqrt(clipped * (flux / total))))
    return amplitude, moduli


def _finish(phase: np.ndarray, support: np.ndarray) -> np.ndarray:
    """The phase modulo 2 pi unwrapped over the support (``unwrap="auto"``), piston removed,
    NaN outside it.

    The images fix the pupil phase only modulo 2 pi per pixel: an iterated solution may hold
    2 pi jumps that no image sees, so both retrievers re-wrap and unwrap their result.
    """
    unwrapped, _ = unwrap(wrap_phase(phase), support, "auto")
    out = np.full(phase.shape, np.nan)
    out[support] = unwrapped[support] - unwrapped[support].mean()
    return out


def error_reduction(
    image: np.ndarray,
    amplitude: np.ndarray,
    plane: FocalPlane,
    max_iterations: int = 500,
    start: np.ndarray | None = None,
    floor: float = MISFIT_FLOOR,
) -> FocalRetrieval:
    """Gerchberg-Saxton error reduction on one in-focus image with the known pupil.

    Parameters
    ----------
    image : ndarray, shape (size, size)
        The measured in-focus frame (any flux; negative read-noise counts are clipped).
    amplitude : ndarray, shape (n, n)
        Known pupil transmission.
    plane : FocalPlane
        The propagation the frame was sampled with.
    max_iterations : int
        Iteration limit (>= 1).
    start : ndarray, shape (n, n), optional
        Starting phase (radians); flat by default.
    floor : float
        Stop once the misfit is below this: the expected misfit of photon noise (a fit
        beyond it fits the noise, the discrepancy principle), :data:`MISFIT_FLOOR` for
        noiseless frames.

    Returns
    -------
    FocalRetrieval
        Stopped when the misfit falls below ``floor``, when an iteration lowers it
        by less than :data:`STALL_TOLERANCE` of itself (converged, possibly to a stagnation
        point), or after ``max_iterations`` (not converged).  The wrapped result is unwrapped
        (``unwrap="auto"``) over the support.
    """
    if not isinstance(max_iterations, (int, np.integer)) or max_iterations < 1:
        raise ValueError(f"max_iterations must be an integer >= 1, got {max_iterations!r}")
    begin = time.perf_counter()
    amplitude, (modulus,) = _check_inputs(plane, [image], amplitude)
    norm = float(np.sum(modulus**2))
    # Single precision halves the FFT time; the misfit floor of a noiseless frame is then
    # ~1e-12 rather than 1e-30, far below any photon-noise floor.
    field = (amplitude * np.exp(1j * (0.0 if start is None else start))).astype(np.complex64)
    previous, iterations = math.inf, 0
    while True:  # the misfit of the current field, then one projection cycle
        focal = plane.forward_fft_order(field)
        magnitude = np.abs(focal)
        misfit = float(np.sum((magnitude - modulus) ** 2, dtype=float)) / norm
        if misfit < floor or previous - misfit < STALL_TOLERANCE * previous:
            stopping = "misfit below floor" if misfit < floor else "misfit stalled"
            converged = True
            break
        if iterations == max_iterations:
            stopping, converged = "iteration limit", False
            break
        previous, iterations = misfit, iterations + 1
        focal *= modulus / np.maximum(magnitude, 1e-30)
        pupil = plane.backward_fft_order(focal)
        field = (amplitude * np.exp(1j * np.angle(pupil))).astype(np.complex64)
    phase = _finish(np.angle(field), amplitude > 0)
    return FocalRetrieval(
        phase, iterations, converged, stopping, misfit, time.perf_counter() - begin
    )


def lbfgs(
    fun: Callable[[np.ndarray], tuple[float, np.ndarray]],
    start: np.ndarray,
    max_iterations: int,
    tolerance: float,
    floor: float = MISFIT_FLOOR,
    memory: int = 10,
) -> tuple[np.ndarray, float, int, bool, str]:
    """Minimise ``fun`` (value and gradient) by L-BFGS with a backtracking Armijo search.

    Written here because scipy's L-BFGS-B spends ~0.1 s per iteration in its bound-constrained
    subspace step at 10^4 unknowns, ten times the two FFTs of a misfit evaluation.

    Returns
    -------
    x, value, iterations, converged, stopping
        The minimiser, its value, the iterations run, whether a stopping rule (not the
        iteration limit) ended it, and which: the relative decrease of one iteration below
        ``tolerance``, the value below ``floor``, or no descent along the search direction.
    """
    x = start.copy()
    value, gradient = fun(x)
    steps: list[tuple[np.ndarray, np.ndarray, float]] = []
    for iteration in range(1, max_iterations + 1):
        # Two-loop recursion: direction = -H gradient from the last `memory` (s, y) pairs.
        direction, alphas = -gradient, []
        for s, y, rho in reversed(steps):
            alphas.append(rho * (s @ direction))
            direction = direction - alphas[-1] * y
        if steps:
            s, y, _ = steps[-1]
            direction = direction * ((s @ y) / (y @ y))
        for (s, y, rho), alpha in zip(steps, reversed(alphas), strict=True):
            direction = direction + (alpha - rho * (y @ direction)) * s
        slope = float(gradient @ direction)
        if slope >= 0:  # not a descent direction (rounding): restart along the gradient
            direction, slope, steps = -gradient, -float(gradient @ gradient), []
        # The first step (no curvature yet) moves the phase by at most 0.3 rad anywhere; later
        # ones take the L-BFGS scaling, whose natural step is 1.
        step = 1.0 if steps else 0.3 / float(np.max(np.abs(direction)))
        for _ in range(LINE_SEARCH_HALVINGS):
            trial = x + step * direction
            new_value, new_gradient = fun(trial)
            if new_value <= value + 1e-4 * step * slope:
                break
            step *= 0.5
        else:  # a minimum to the precision of the search, or a hopelessly bad model
            return x, value, iteration, True, "no descent along the search direction"
        s, y = trial - x, new_gradient - gradient
        if s @ y > 0:
            steps = [*steps[-(memory - 1) :], (s, y, 1.0 / (s @ y))]
        decrease = value - new_value
        x, value, gradient = trial, new_value, new_gradient
        if value < floor:
            return x, value, iteration, True, "misfit below floor"
        if decrease <= tolerance * value:
            return x, value, iteration, True, "relative decrease below tolerance"
    return x, value, max_iterations, False, "iteration limit"


def _diversity_misfit(
    plane: FocalPlane,
    amplitude: np.ndarray,
    moduli: list[np.ndarray],
    diversities: Sequence[np.ndarray],
) -> Callable[[np.ndarray], tuple[float, np.ndarray]]:
    """``L`` and its gradient (module docstring) as a function of the support pixels' phase."""
    support = amplitude > 0
    transmitted = amplitude[support]
    known = [np.asarray(d, dtype=float)[support] for d in diversities]
    norm = float(sum(np.sum(m**2) for m in moduli))

    def misfit(values: np.ndarray) -> tuple[float, np.ndarray]:
        total, gradient = 0.0, np.zeros_like(values)
        for modulus, delta in zip(moduli, known, strict=True):
            lit = transmitted * np.exp(1j * (values + delta))
            pupil = np.zeros((plane.n, plane.n), dtype=complex)
            pupil[support] = lit
            focal = plane.forward_fft_order(pupil)
            magnitude = np.abs(focal)
            total += float(np.sum((magnitude - modulus) ** 2))
            residual = focal * (1 - modulus / np.maximum(magnitude, 1e-30))
            back = plane.backward_fft_order(residual)[support]
            gradient += 2 * np.imag(np.conj(lit) * back)
        return total / norm, gradient / norm

    return misfit


def phase_diversity(
    images: Sequence[np.ndarray],
    diversities: Sequence[np.ndarray],
    amplitude: np.ndarray,
    plane: FocalPlane,
    modes: np.ndarray | None = None,
    max_iterations: int = 300,
    tolerance: float = 1e-6,
    floor: float = MISFIT_FLOOR,
) -> FocalRetrieval:
    """Phase diversity: frames with known diversity phases, the misfit minimised by L-BFGS.

    Parameters
    ----------
    images : sequence of ndarray, shape (size, size)
        The measured frames (e.g. in focus and defocused), each of any flux.
    diversities : sequence of ndarray, shape (n, n)
        The known phase added in each frame (radians; zeros for the in-focus frame).
    amplitude : ndarray, shape (n, n)
        Known pupil transmission.
    plane : FocalPlane
        The propagation the frames were sampled with.
    modes : ndarray, shape (k, n, n), optional
        A modal basis (e.g. low-order Zernikes) fitted first, from a flat start; its fit
        starts the pixel-wise one.  Without it the pixel-wise fit starts flat.  The modal
        start converges sooner (measured: 17 iterations in all against 100 for 0.25 waves
        RMS of defocus, coma and spherical on a 129-sample pupil, both to 1e-7 waves).
    max_iterations : int
        L-BFGS iteration limit of each stage (>= 1).
    tolerance : float
        Each stage stops when an iteration lowers the misfit by less than this fraction (> 0).
    floor : float
        ... or when the misfit is below this (the photon-noise misfit, as for
        :func:`error_reduction`).

    Returns
    -------
    FocalRetrieval
        ``iterations`` counts both stages; ``stopping`` names the pixel stage's rule.
    """
    if len(images) != len(diversities) or len(images) < 1:
        raise ValueError(
            f"phase diversity needs one diversity phase per image, got {len(images)} images and "
            f"{len(diversities)} diversities"
        )
    if not isinstance(max_iterations, (int, np.integer)) or max_iterations < 1:
        raise ValueError(f"max_iterations must be an integer >= 1, got {max_iterations!r}")
    if not (math.isfinite(tolerance) and tolerance > 0):
        raise ValueError(f"tolerance must be a finite number > 0, got {tolerance!r}")
    begin = time.perf_counter()
    amplitude, moduli = _check_inputs(plane, images, amplitude)
    support = amplitude > 0
    misfit = _diversity_misfit(plane, amplitude, moduli, diversities)
    values, iterations = np.zeros(int(support.sum())), 0
    if modes is not None:
        basis = np.asarray(modes, dtype=float)[:, support]  # (k, pixels)

        def modal(coefficients: np.ndarray) -> tuple[float, np.ndarray]:
            value, gradient = misfit(coefficients @ basis)
            return value, basis @ gradient

        coefficients, _, iterations, _, _ = lbfgs(
            modal, np.zeros(len(basis)), max_iterations, tolerance, floor
        )
        values = coefficients @ basis
    values, value, count, converged, stopping = lbfgs(
        misfit, values, max_iterations, tolerance, floor
    )
    phase = np.zeros((plane.n, plane.n))
    phase[support] = values
    phase = _finish(phase, support)
    return FocalRetrieval(
        phase, iterations + count, converged, stopping, value, time.perf_counter() - begin
    )
