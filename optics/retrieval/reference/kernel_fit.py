"""Self-calibration: the deconvolution fits its reference kernel to the frame it solves.

The header's geometry is a nominal: a reference hole a few percent larger than drawn, a
baseline one percent off (2.6 pupil pixels at ``tiwfs simulate``'s defaults), a soft edge,
all change the kernel the lobe was made with, and a kernel that is not the frame's turns
into rings at its spectral zeros.  Only the true kernel lets the support-constrained field
fit the over-determined lobe, so :func:`fit_kernel` fits the kernel's parameters to it by
variable projection: for parameters ``p`` the field ``U(p)`` is the least-squares solution
in the kernel ``k(p)`` (a PCG solve, warm-started from the last).  The radius (and the edge)
follow the misfit ``||A(p) U(p) - L||``: a scan, then Gauss-Newton steps with Kaufman's
Jacobian, the columns ``P (U * dk/dp_j)`` with ``P`` the projection off the range of ``A``
on the support (one short solve per parameter: the part of a kernel change the field can
absorb is no information on the kernel).  The centre does not: the edge ring of free field
absorbs a kernel shift into a shift of the field, so the centre follows the field's
footprint back onto the support.

The parameters (:class:`~tiwfs.optics.retrieval.reference.kernel_report.KernelParameters`): the
reference centre's offset from the header's baseline vector (pupil pixels, x and y), its
radius change (percent) and, for the band-limited model, the variance of a Gaussian
softening of its edge (pupil pixels squared, negative for a sharper edge; an edge profile).
Kernels for the fit come from the solver's own sampling of a disk
(``DeconvolutionSolver._sample_kernel``), their derivatives by central differences on the
small kernel box (no solve). The fit costs 20 to 40 solves on the retriever's first frame
only; its result, :class:`~tiwfs.optics.retrieval.reference.kernel_report.KernelFit`, is kept
with the model and reported with every retrieval.

Bounds: the centre moves at most
:data:`~tiwfs.optics.retrieval.reference.kernel_report.MAX_SHIFT_PIXELS`, the radius at most
:data:`~tiwfs.optics.retrieval.reference.kernel_report.MAX_RADIUS_PERCENT`; a fit that ends on
a bound means the header is further off than the solver can follow, and
:meth:`~tiwfs.optics.retrieval.reference.kernel_report.KernelFit.refusal` names the card.
"""

from __future__ import annotations

import math
import time
from dataclasses import asdict, replace

import numpy as np
from scipy import ndimage

from tiwfs.optics.pupil.apertures import CircularPupil
from tiwfs.optics.retrieval.instrument_model import CONTINUOUS
from tiwfs.optics.retrieval.reference.kernel_report import (
    MAX_RADIUS_PERCENT,
    MAX_SHIFT_PIXELS,
    KernelFit,
    KernelParameters,
)

#: Pixels of kernel box the fit needs beyond the nominal disk: the largest shift plus the
#: largest radius change of a reference up to 8 pixels in radius.
FIT_MARGIN = 6.0
#: Largest edge softening (variance of its Gaussian, pupil pixels squared, either sign) of
#: the band-limited reference.
MAX_EDGE_VARIANCE = 2.0
#: Gauss-Newton steps at most, and the largest parameter change (in the units above) below
#: which the fit has converged.
MAX_STEPS = 6
STEP_TOLERANCE = 2e-3
#: Amplitude levels (over the median) between which a field's footprint rises from 0 to 1.
FOOTPRINT_LEVELS = (0.25, 0.75)
#: Gaussian smoothing (pixels, RMS) of the support and the footprint before their shift is
#: fitted: the support's gradient then spans a few pixels across its edge.
FOOTPRINT_SMOOTHING = 1.0
#: Standard deviations of its noise beyond which a footprint's shift moves the centre.
SHIFT_SIGMAS = 3.0
#: Centring moves (one solve each) before and after the radius scan.
CENTRING_MOVES = 2
#: PCG iterations of the scan's and the centring's solves (each warm-started from the last):
#: enough to rank the radii, not to converge.
SCAN_ITERATIONS = 20
#: The radius changes (percent) scanned for the best start of the Gauss-Newton steps.
RADIUS_SCAN = tuple(range(-16, 17, 4))
#: A fitted misfit below this multiple of the noise-only residual is the noise's: the models
#: and an edge profile are not told apart by it.
NOISE_DOMINATED = 1.5
#: Fraction of the noise floor's misfit energy by which the header's kernel may exceed it
#: and still count as fitting the frame (the acceptance guard's misfit_significance).
FIT_SIGNIFICANCE = 1.5
#: Halvings of a Gauss-Newton step on the kernel's shape that does not lower the misfit.
HALVINGS = 3
#: Central-difference step of the kernel derivatives (in the parameters' units).
DIFFERENCE = 0.05
#: PCG iterations of each projection solve: the projection needs the field's response to a
#: kernel change only roughly; its error scales the step, not its fixed point.
PROJECTION_ITERATIONS = 25


def _real(values: np.ndarray) -> np.ndarray:
    """A complex array as one real vector (real parts, then imaginary parts)."""
    flat = values.ravel()
    return np.concatenate([flat.real, flat.imag]).astype(np.float64)


class _Fit:
    """The state of one fit: the solver, its chosen model, the lobe and the kernel family."""

    def __init__(self, solver, lobe: np.ndarray, tau: float, reference: CircularPupil, model):
        self.solver, self.lobe, self.tau = solver, lobe, tau
        self.reference = reference
        self.pixel = solver.grid.sampling.pupil_pixel
        self.solves = 0
        self.use(model)

    def use(self, model) -> None:
        """Fit ``model`` from now on (its parameters: the band model's edge variance too)."""
        self.model = model
        self.count = 4 if model.sampling == "band" else 3
        limits = (MAX_SHIFT_PIXELS, MAX_SHIFT_PIXELS, MAX_RADIUS_PERCENT, MAX_EDGE_VARIANCE)
        self.limits = np.array(limits[: self.count])
        # The support on the model's box, smoothed over a pixel, and its gradient: where the
        # footprint of a field solved with the true kernel centre lies, and how a shift of
        # it reads (only near the edges, where the gradient is).
        (oy, ox), (ny, nx) = model.origin, model.size
        mask = self.solver.mask[oy : oy + ny, ox : ox + nx].astype(float)
        self.template = ndimage.gaussian_filter(mask, FOOTPRINT_SMOOTHING)
        gy, gx = np.gradient(self.template)
        self.gradient = np.stack([gx.ravel(), gy.ravel()], axis=1)
        self.interior = self.template > 0.99

    def reference_at(self, p: np.ndarray) -> CircularPupil:
        cx, cy = self.reference.center
        return replace(
            self.reference,
            radius=self.reference.radius * (1 + 0.01 * p[2]),
            center=(cx + p[0] * self.pixel, cy + p[1] * self.pixel),
        )

    def kernel(self, p: np.ndarray) -> np.ndarray:
        ky, kx = self.model.kernel_box
        variance = p[3] if self.count > 3 and p.size > 3 else 0.0
        return self.solver._sample_kernel(
            self.reference_at(p), self.model.sampling, ky, kx, variance
        )

    def solve(
        self,
        p: np.ndarray,
        start: np.ndarray | None,
        iterations: int | None = None,
        tau: float | None = None,
    ) -> tuple[np.ndarray, np.ndarray]:
        """The field in kernel ``k(p)`` (at most ``iterations`` PCG iterations, default the
        solver's; weight ``tau``, default the fit's) and its residual ``A U - L`` on the
        padded grid."""
        self.model.set_kernel(self.kernel(p), self.model.filters.shape)
        tau = self.tau if tau is None else tau
        field, _ = self.solver.solve(self.lobe, tau, self.model, iterations, start)
        self.solves += 1
        return field, self.solver._lobe_error(self.lobe, field, self.model)

    def misfit(self, error: np.ndarray) -> float:
        return self.solver._relative(self.lobe, error, self.model)

    def field_offset(self, field: np.ndarray) -> np.ndarray:
        """The shift (pixels ``(x, y)``) of the field's footprint from the support's.

        The footprint is the amplitude over its median inside the support, saturated to
        ``[0, 1]`` between :data:`FOOTPRINT_LEVELS` and smoothed like the support: the
        edges carry it, not the interior's amplitude, which a detector's pixel response
        tilts across the pupil.  The shift is the least-squares fit of the footprint's
        difference from the smoothed support by the support's gradient, so that only the
        pixels near the edges count: a centroid over the whole box also counted the noise
        of every pixel in the edge ring (1.3 pixels off on a correct header at 1e6
        photons).  Under noise each component is kept only beyond :data:`SHIFT_SIGMAS` of
        its noise (from the fit's residual), else 0."""
        amplitude = np.abs(field)
        inside = amplitude[self.interior]
        median = np.median(inside) if inside.size and np.median(inside) > 0 else 1.0
        low, high = FOOTPRINT_LEVELS
        footprint = np.clip((amplitude / median - low) / (high - low), 0.0, 1.0)
        footprint = ndimage.gaussian_filter(footprint, FOOTPRINT_SMOOTHING)
        # footprint(q) = support(q - offset): difference = -offset . gradient.
        difference = (footprint - self.template).ravel()
        offset = -np.linalg.lstsq(self.gradient, difference, rcond=None)[0]
        # Its noise: the fit's residual, correlated over the smoothing's area 4 pi s^2.
        residual = difference + self.gradient @ offset
        variance = residual @ residual / max(residual.size - 2, 1)
        variance *= 4 * np.pi * FOOTPRINT_SMOOTHING**2
        sigma = np.sqrt(variance * np.diag(np.linalg.inv(self.gradient.T @ self.gradient)))
        # A shift the footprint's noise explains is no shift (a correct header at 1e6
        # photons read 0.5 pixel off without this); on a noiseless frame the residual is the
        # model's, not noise, and every move counts.
        if self.solver.last_noise_residual <= self.solver.rounding_noise:
            return offset
        return np.where(np.abs(offset) > SHIFT_SIGMAS * sigma, offset, 0.0)

    def jacobian(self, p: np.ndarray, field: np.ndarray, indices) -> np.ndarray:
        """Kaufman's variable-projection Jacobian, one real column per parameter index."""
        model, filters = self.model, self.model.filters
        shape = filters.shape
        grid = np.zeros(shape, dtype=np.complex64)
        grid[: field.shape[0], : field.shape[1]] = field
        zeros = np.zeros_like(field)
        columns = []
        for index in indices:
            step = np.zeros(self.count)
            step[index] = DIFFERENCE
            derivative = (self.kernel(p + step) - self.kernel(p - step)) / (2 * DIFFERENCE)
            change = filters.apply(grid, model.kernel_response(derivative, shape), project=False)
            rhs = filters.apply(change, model.matched_response)  # P_S A^H (U * dk/dp_j)
            absorbed, _ = self.solver.solve(
                self.lobe,
                self.tau,
                model,
                max_iterations=PROJECTION_ITERATIONS,
                start=zeros,
                rhs=rhs,
            )
            self.solves += 1
            columns.append(_real(change - self.solver.predict(absorbed, model)))
        return np.stack(columns, axis=1)


def _parabola_minimum(x: np.ndarray, y: np.ndarray) -> float:
    """The vertex of the parabola through the smallest sample of ``y`` and its neighbours
    (the sample itself at the scan's ends or where the three do not curve upwards)."""
    best = int(np.argmin(y))
    if best == 0 or best == x.size - 1:
        return float(x[best])
    step = x[best] - x[best - 1]  # the scan is uniform
    y0, y1, y2 = y[best - 1 : best + 2]
    curvature = (y0 - 2 * y1 + y2) / step**2
    if curvature <= 0:
        return float(x[best])
    return float(x[best] - (y2 - y0) / (2 * step) / curvature)


def fit_kernel(solver, lobe: np.ndarray, tau: float, choice_tau: float = 0.0) -> KernelFit:
    """Fit the reference kernel of the solver's continuous models to one lobe (module
    docstring), choose between them, and leave the solver's :attr:`model` the chosen one,
    with its kernel fitted.

    1. The centre: the field's intensity centroid against the support's, twice (a kernel
       ``d`` pixels off puts the field ``-d`` off; the edge ring of free field absorbs the
       shift into the data misfit almost entirely, 5.2e-4 against 2.9e-4 for a 2.6-pixel
       shift, but not into the field's place).
    2. The radius: the misfit is not convex in it (a reference 10 % too small: the misfit
       rises for smaller radii before it falls towards the true one), so a scan of
       :data:`RADIUS_SCAN` keeps the best, then the centre again.
    3. The continuous models, each with that centre and radius, compete on their solved
       misfits (the exact-area one wins on periodically transformed grey edges, the
       band-limited one on finite detectors).
    4. Gauss-Newton steps on the radius (and the band model's edge variance), halved until
       the misfit falls, each with a centring move.

    Parameters
    ----------
    solver : DeconvolutionSolver
        Its current :attr:`model` a continuous one, where the fit starts; the fit runs in
        models of its own (:func:`continuous_models`, ``wide``) and leaves the solver's
        untouched (:func:`fit_or_keep` puts the fitted kernel in them).
    lobe : ndarray
        The lobe (reference tilt demodulated).
    tau : float
        The regularisation weight of the fit's solves.
    choice_tau : float
        The frame's own weight, at which the continuous models are compared under noise.
    """
    start_time = time.perf_counter()
    reference = solver.fit_reference
    header_center, header_radius = solver.header_reference or (reference.center, reference.radius)
    # The fit moves and resizes the kernel in wider boxes than the solver keeps.
    wide = continuous_models(solver, reference, wide=True)
    start = next((m for m in wide if m.sampling == solver.model.sampling), wide[0])
    fit = _Fit(solver, lobe, tau, reference, start)
    p = np.zeros(4)
    field, error = fit.solve(p, None)
    initial = fit.misfit(error)

    def centre(p, field):
        for _ in range(CENTRING_MOVES):
            p = p.copy()
            p[:2] = np.clip(p[:2] - fit.field_offset(field), -fit.limits[:2], fit.limits[:2])
            field, _ = fit.solve(p, field, SCAN_ITERATIONS)
        return p, field

    p, field = centre(p, field)
    scanned = []
    for percent in RADIUS_SCAN:
        trial = p.copy()
        trial[2] = percent
        trial_field, trial_error = fit.solve(trial, field, SCAN_ITERATIONS)
        scanned.append(fit.misfit(trial_error))
    p[2] = _parabola_minimum(np.array(RADIUS_SCAN, dtype=float), np.array(scanned))
    field, _ = fit.solve(p, field, SCAN_ITERATIONS)
    p, field = centre(p, field)
    candidates = []
    for model in wide:
        fit.use(model)
        trial_field, trial_error = fit.solve(p, None)
        candidates.append((fit.misfit(trial_error), model, trial_field, trial_error))
    misfit, model, field, error = min(candidates, key=lambda candidate: candidate[0])
    # Under noise the unregularised misfits do not tell the models apart (the exact-area one
    # "won" HCIPy's frames at 1e9 photons and erred 0.0041 against the band one's 0.0029),
    # the regularised solves' misfits do (as the retriever's converged choice makes them),
    # and an edge profile would fit the noise (0.0042 against 0.0030): centre and radius only.
    noisy = misfit < NOISE_DOMINATED * solver.last_noise_residual
    if noisy and choice_tau > tau:
        regularised = []
        for _, rival, _, _ in candidates:
            fit.use(rival)
            trial_field, _ = fit.solve(p, None, tau=choice_tau)
            regularised.append(solver.relative_residual(lobe, trial_field, rival))
        model = candidates[int(np.argmin(regularised))][1]
        misfit, model, field, error = next(c for c in candidates if c[1] is model)
    fit.use(model)
    shape_indices = [2] if noisy else list(range(2, fit.count))
    p = p[: fit.count]
    steps = 0
    jacobian = fit.jacobian(p, field, shape_indices)
    while steps < MAX_STEPS:
        steps += 1
        update = np.zeros(fit.count)
        update[:2] = -fit.field_offset(field)
        update[shape_indices] = np.linalg.lstsq(jacobian, -_real(error), rcond=None)[0]
        for _ in range(HALVINGS + 1):
            trial = np.clip(p + update, -fit.limits, fit.limits)
            trial_field, trial_error = fit.solve(trial, field)
            trial_misfit = fit.misfit(trial_error)
            if trial_misfit < misfit:
                break
            update /= 2
        else:
            break  # no step along this Jacobian lowers the misfit: converged
        p, field, error, misfit = trial, trial_field, trial_error, trial_misfit
        if np.abs(update).max() < STEP_TOLERANCE:
            break
        jacobian = fit.jacobian(p, field, shape_indices)
    variance = float(np.sum(_real(error) ** 2)) / max(jacobian.shape[0] - fit.count, 1)
    try:
        sigma = np.sqrt(np.diag(np.linalg.inv(jacobian.T @ jacobian)) * variance)
    except np.linalg.LinAlgError:
        sigma = np.full(len(shape_indices), math.inf)
    # The centre's uncertainty: the field's centroid offset left, the scale of a next move.
    uncertainty = np.zeros(fit.count)
    uncertainty[:2] = np.abs(fit.field_offset(field))
    uncertainty[shape_indices] = sigma
    names = list(asdict(KernelParameters()))[: fit.count]
    on_bound = tuple(
        name
        for name, value, limit in zip(names, p, fit.limits, strict=True)
        if abs(value) >= limit * (1 - 1e-9) and name != "edge_variance"
    )
    fitted = fit.reference_at(p)
    return KernelFit(
        sampling=str(fit.model.sampling),
        parameters=KernelParameters.from_vector(np.pad(p, (0, 4 - fit.count))),
        uncertainty=KernelParameters.from_vector(np.pad(uncertainty, (0, 4 - fit.count))),
        center=(float(fitted.center[0]), float(fitted.center[1])),
        radius=float(fitted.radius),
        nominal_center=tuple(float(v) for v in header_center),
        nominal_radius=float(header_radius),
        pixel=fit.pixel,
        misfit=misfit,
        initial_misfit=initial,
        steps=steps,
        solves=fit.solves,
        seconds=time.perf_counter() - start_time,
        on_bound=on_bound,
    )


def continuous_models(solver, reference, edge_variance: float = 0.0, wide: bool = False) -> list:
    """The solver's continuous candidate models with the kernel of ``reference`` (the band
    one's edge softened by ``edge_variance``): in a box :data:`FIT_MARGIN` pixels wider and
    whole (``wide``, for the fit to move and resize it), else in the solver's usual box
    around it."""
    reach = solver.kernel_reach + (FIT_MARGIN if wide else 0.0)
    ky, kx = solver._kernel_box(max(solver.kernel_margin, reach), reference)
    box = (ky, kx, solver.trim_kernel and not wide)
    return [
        solver._model(
            sampling,
            solver.support,
            reference,
            solver.edge_ring,
            solver.fft_backend,
            box,
            edge_variance,
        )
        for sampling in solver.samplings
        if sampling in CONTINUOUS
    ]


def fit_or_keep(solver, lobe: np.ndarray, tau: float, pixel_choice) -> KernelFit | None:
    """Fit the solver's continuous models' kernel (:func:`fit_kernel`, which also chooses
    between them) and keep the fit if it explains the frame: its misfit, less the noise's,
    must predict less than the solver's ``fit_trust`` waves (a reference outside the disk
    family, e.g. an aberrated arm, is not fitted but misfitted: back to the header's
    kernels, the fit kept as ``untrusted_calibration``), and it must fit better than the
    pixel-centre model ``pixel_choice`` the trials chose, if they chose one.  Sets the
    solver's ``model``; returns the fit kept, or ``None``."""
    solver.fit_pending = False
    if explained_by_noise(solver, lobe):
        # The header's kernel already fits the frame to its noise: nothing to learn from it
        # (fitted anyway, the scans chased the noise: REFDIAM +9 % on correct headers).
        # The pixel-centre trial's choice is kept only where it too fits within the noise
        # (val22's POPPY frame at 1e9 photons: kept unjudged, it misfit the guard's test and
        # fell back; its HCIPy and POPPY frames at 1024 fit it best, 0.0030 waves).
        continuous = solver.model
        if pixel_choice is not None:
            solver.model = pixel_choice
            if explained_by_noise(solver, lobe):
                return None
            solver.model = continuous
        solver.model = converged_choice(solver, lobe, tau)
        return None
    fit = fit_kernel(solver, lobe, 0.0, tau)
    misfit = math.sqrt(max(fit.misfit**2 - solver.last_noise_residual**2, 0.0))
    if solver.misfit_gain * misfit > solver.fit_trust:
        solver.untrusted_calibration = fit  # the solver's models keep the header's kernel
        solver.model = pixel_choice or solver.model
        return None
    if pixel_choice is not None:
        trial, _ = solver.solve(lobe, tau, pixel_choice)
        if solver.relative_residual(lobe, trial, pixel_choice) < fit.misfit:
            solver.model = pixel_choice
            return None
    # The fitted kernel into the solver's own boxes (trimmed as before the fit: later frames
    # cost what they did), for every continuous model.
    fitted = replace(solver.fit_reference, radius=fit.radius, center=fit.center)
    compact = {
        model.sampling: model
        for model in continuous_models(solver, fitted, fit.parameters.edge_variance)
    }
    solver.models = [compact.get(model.sampling, model) for model in solver.models]
    solver.model = next(m for m in solver.models if str(m.sampling) == fit.sampling)
    return fit


def untrusted_fit_note(solver, result) -> str | None:
    """What a fit not kept (``solver.untrusted_calibration``, where ``result``, a
    ``Retrieval``, has no kept fit) tells the user: ``None`` where the header's kernel
    explains the frame (its data misfit beyond the noise predicts at most ``fit_trust``
    waves: a segmented pupil's fit not kept, REFDIAM +3.6 % on a right header, was a false
    alarm), else the warning naming the cards.  Raises ``ValueError`` where the fit ended
    on its bound and the guard kept that misfitting map: the header cannot be reconciled
    with the frame (BASELINE 2 % off on a 96-pixel pupil: kept with a warning, 0.115 waves
    from the right header's map)."""
    untrusted = (
        getattr(solver, "untrusted_calibration", None) if result.calibration is None else None
    )
    if untrusted is None:
        return None
    verdict = result.acceptance
    excess = math.sqrt(max(verdict.data_residual**2 - verdict.noise_residual**2, 0.0))
    contradicted = solver.misfit_gain * excess > solver.fit_trust
    if untrusted.refusal() is None:
        return untrusted.untrusted_note() if contradicted else None
    if contradicted and not result.fell_back:
        raise ValueError(
            f"{untrusted.refusal()}; the map of the header's kernel misfits the frame by "
            f"{verdict.data_residual:.3g} (its noise: {verdict.noise_residual:.3g}), "
            f"predicting {solver.misfit_gain * excess:.3g} waves of error: correct the card"
        )
    return untrusted.untrusted_note()


def explained_by_noise(solver, lobe: np.ndarray) -> bool:
    """Whether the solver's current model, with the header's kernel, fits the lobe within
    the frame's noise: its misfit against the noise floor of the same model, the misfit of
    its own model lobe plus the frame's noise sample (``solver.noise_sample``, the lobe
    source's ``noise_lobe``) solved again, as the acceptance guard's bootstrap measures it.
    A frame without a noise sample (noiseless, or no lags of noise alone) is never
    explained by its noise."""
    noise = getattr(solver, "noise_sample", None)
    if noise is None or solver.last_noise_residual <= solver.rounding_noise:
        return False
    model = solver.model
    field, _ = solver.solve(lobe, 0.0, model)
    misfit = solver.relative_residual(lobe, field, model)
    synthetic = solver._model_lobe(field, lobe) + noise
    again, _ = solver.solve(synthetic, 0.0, model)
    floor = solver.relative_residual(synthetic, again, model)
    return misfit**2 <= (1 + FIT_SIGNIFICANCE) * floor**2


def converged_choice(solver, lobe: np.ndarray, tau: float):
    """The solver's continuous model whose converged solution fits the lobe best: the
    exact-area and band-limited models part only late (the band one converges faster, ahead
    after 30 iterations on grey-edged frames the exact one fits twice as well at 80)."""
    rivals = [model for model in solver.models if model.sampling in CONTINUOUS]
    if len(rivals) < 2:
        return solver.model
    misfits = [solver.relative_residual(lobe, solver.solve(lobe, tau, m)[0], m) for m in rivals]
    return rivals[int(np.argmin(misfits))]


def for_finite_detector(solver) -> None:
    """Where the frame's detector cuts the PSF (its central term leaks into the lobe), no
    pixel-centre trial's win skips the kernel fit: that model is the periodic transform of a
    frame drawn on the pupil grid, which never leaks, and on other simulators' frames its
    trials won by more than ``pixel_fit_ratio`` before any kernel was fitted (val22, 1024
    pixels, noiseless: 0.0043 waves against the fitted band model's 0.0016).  It stays a
    candidate (at 1e9 photons it fitted those frames best: 0.0030 waves)."""
    solver.finite_detector = True
