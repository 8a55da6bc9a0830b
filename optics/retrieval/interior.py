"""The deconvolved map's interior from a smooth-phase inversion of the reference disk's average.

Inside ``R - r`` the plain estimate ``P`` (the lobe read at the pupil, eq. 17) is the pupil
field averaged over the reference disk, exactly: ``P = kappa (*) E`` with ``kappa`` the disk
of radius ``r`` at the kernel's centre (sampled as the solver's model samples its reference),
and no rim enters.  Where the phase is smooth that average is inverted directly:
``E = S exp(i phi)`` with ``phi`` a polynomial of order 8 in ``(x / R, y / R)`` (the
:data:`MODES` first Noll Zernikes, which span it; ``S`` the support; each part of a support
that falls in parts, segments, with its own piston, tip and tilt) is fitted to ``P`` on the
interior by Gauss-Newton on the phase residual ``rho = arg(P conj(kappa (*) E))``,
started from a least-squares fit of the wrapped phase differences of ``P`` (no unwrapping).
The map there is ``phi`` plus ``rho`` smoothed over half the disk's radius (what the
polynomial leaves, read as the plain method reads it).  A disk's average leaves harmonic
phases (tilt, astigmatism, trefoil; defocus up to a piston) unchanged and shifts the others
by about ``(r^2 / 8) Laplacian(phi)``: the fit predicts that shift from the model and takes it
off, and it never sees the rim, where another simulator's frame and our model differ most.

The interior is used only where the data say the phase is smooth: the residual's RMS beyond
the frame's phase noise (``rho`` per pixel against the noise power per lag sample) at most
:data:`UNEXPLAINED_LIMIT` waves.  Turbulence leaves far more (0.04 waves on Table 1's case 4)
and keeps the deconvolved interior.  docs/methods.md §2.9 gives the measurements.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy import ndimage

from tiwfs.optics.pupil.apertures import CircularPupil, farther_than, transmission
from tiwfs.optics.pupil.zernike import zernike_basis
from tiwfs.optics.retrieval.fft_plans import CirculantFilter, fast_length

#: Noll Zernikes fitted to the interior's phase: every radial order up to 8 (they span the
#: polynomials of total degree 8 in x and y).
MODES = 45
#: Waves of residual RMS, beyond the frame's phase noise, up to which the phase is smooth
#: enough for the interior inversion (measured: 2.7e-5 to 4.4e-5 on noiseless HCIPy frames of
#: Zernike terms, 1e-8 to 1.4e-7 on Table 1's cases 1 to 3, 0.04 on case 4's turbulence).
UNEXPLAINED_LIMIT = 1e-4
#: Most Gauss-Newton steps after the start.  The Jacobian is the one at zero phase (built once),
#: so a steep phase converges linearly: 0.45 waves of coma, spherical and defocus left 1.4e-4,
#: 7.5e-5, 6.0e-5 and 5.7e-5 waves after 2 to 5 steps, 5.6e-5 after 8.  The fit stops earlier
#: once a step lowers the residual by less than :data:`SETTLED` of itself (the suite's HCIPy
#: frames: after 2 or 3).
MAX_STEPS = 8
SETTLED = 0.02
#: After the first step, a residual this many times :data:`UNEXPLAINED_LIMIT` ends the fit:
#: no further step brings it down to the limit (Table 1's case 4: 0.04 waves).
ROUGH_FACTOR = 30
#: The normal equations' ridge, relative to their mean diagonal (:class:`LeastSquares`).
RIDGE = 1e-12
#: Pupil pixels by which a fit must move the reference's centre for the interior to take the
#: fitted centre rather than the geometry's (see :func:`refine_interior`).
CENTER_SHIFT = 0.1


@dataclass(frozen=True)
class InteriorFit:
    """What the interior inversion found on one frame.

    Attributes
    ----------
    used : bool
        Whether the map's interior came from it (else from the deconvolution).
    unexplained : float
        Waves: the residual's RMS beyond the phase noise (``nan`` where not fitted).
    noise : float
        Waves: the frame's phase noise per pixel on the interior, from its noise power.
    pixels : int
        Interior pixels (farther than ``r`` from the support's edge).
    """

    used: bool
    unexplained: float
    noise: float
    pixels: int

    @property
    def name(self) -> str:
        """The record's name of what made the interior."""
        return "smooth-phase inversion" if self.used else "deconvolved"


def disk_kernel(
    reference: CircularPupil, pixel: float, whole: tuple[int, int], sampling: int | str
) -> tuple[np.ndarray, int]:
    """The disk a plain value averages, as a kernel over pupil-pixel offsets ``d`` from the
    point (``-h .. h``; returned with ``h``): the reference aperture's transmission
    (:func:`~tiwfs.optics.pupil.apertures.transmission`, ``sampling`` as the solver's model
    samples it) at the pupil pixels ``d + whole`` (``whole``: the ``(row, column)`` pixels the
    lobe was read at), normalised to unit sum."""
    cx, cy = reference.center
    reach = reference.radius / pixel + max(abs(cy / pixel - whole[0]), abs(cx / pixel - whole[1]))
    half = int(math.ceil(reach)) + 1
    offsets = np.arange(-half, half + 1)
    rows, columns = (offsets + whole[0]) * pixel, (offsets + whole[1]) * pixel
    kernel = transmission(reference, columns[None, :], rows[:, None], pixel, sampling)
    return kernel / kernel.sum(), half


def segment_modes(
    mask: np.ndarray, x: np.ndarray, y: np.ndarray, radius: float
) -> tuple[np.ndarray, int, np.ndarray]:
    """Piston, tip and tilt of each part of the support but the first (segments, or the
    pieces spider vanes cut an annulus into): shape ``(3 (n - 1), ny, nx)``, ``n`` and the
    parts' labels (1 to ``n``).  A segmented mirror's phase is smooth on each segment, not
    across the gaps."""
    labels, parts = ndimage.label(mask)
    modes = [
        (labels == part) * factor
        for part in range(2, parts + 1)
        for factor in (1.0, x[None, :] / radius, y[:, None] / radius)
    ]
    return np.array(modes).reshape(-1, *mask.shape), parts, labels


class LeastSquares:
    """The least-squares coefficients ``c`` of ``sum_i c_i A[i] ~ b`` for one design ``A``
    (modes x samples), by its normal equations, a tiny ridge (:data:`RIDGE` of their mean
    diagonal) guarding modes the samples do not tell apart.

    Products by ``numpy.einsum`` (its own loops) and a 45 x 45 solve: a BLAS product or a
    pseudo-inverse of the tall design rounds differently with the process's number of BLAS
    threads (measured: ``pinv`` and its product under one thread and under two differ in the
    last bits), and a map must repeat bit for bit in every process."""

    def __init__(self, design: np.ndarray) -> None:
        # Double precision: the normal equations square the design's condition (3e4 on the
        # suite's hexagonal segments); the disk averages come in single precision.
        self.design = design.astype(np.float64)
        normal = np.einsum("ik,jk->ij", self.design, self.design)
        self.normal = normal + RIDGE * np.trace(normal) / len(normal) * np.eye(len(normal))

    def __call__(self, samples: np.ndarray) -> np.ndarray:
        return np.linalg.solve(self.normal, np.einsum("ij,j->i", self.design, samples))


class InteriorInversion:
    """The interior inversion on one grid (module docstring), reusable over frames.

    Parameters
    ----------
    mask : ndarray of bool
        The main support on the grid of the plain estimate.
    x, y : ndarray
        The grid's pupil coordinates (m); ``pixel`` their step.
    pupil_radius, reference_radius : float
        ``R`` and ``r`` (m).
    kernel : ndarray
        The disk each plain value averages (:func:`disk_kernel`), ``(2h + 1)`` square.
    backend : str
        The transforms' back-end (:class:`~tiwfs.optics.retrieval.fft_plans.CirculantFilter`;
        the solver's ``fft_backend``).
    """

    def __init__(
        self,
        mask: np.ndarray,
        x: np.ndarray,
        y: np.ndarray,
        pixel: float,
        pupil_radius: float,
        reference_radius: float,
        kernel: np.ndarray,
        backend: str = "auto",
    ) -> None:
        self.interior = farther_than(mask, pixel, reference_radius)
        self.pixels = int(self.interior.sum())
        # The residual's smoothing over r / 2, normalised over the interior alone: its weight.
        self.smoothing = 0.5 * reference_radius / pixel
        self.smoothed_weight = np.maximum(
            ndimage.gaussian_filter(self.interior.astype(float), self.smoothing), 1e-12
        )
        self.half = kernel.shape[0] // 2
        shape = tuple(fast_length(n + 2 * self.half) for n in mask.shape)
        padded = np.zeros(shape)
        padded[: kernel.shape[0], : kernel.shape[1]] = kernel
        # P[q] = sum_d E[q + d] kappa[d]: a correlation, the kernel's index d at -half .. half.
        spectrum = np.conj(np.fft.fft2(np.roll(padded, (-self.half, -self.half), (0, 1))))
        # Single precision, the solver's transforms: their rounding (~1e-7 of the field) is
        # 1e-8 waves of phase.
        self.filter = CirculantFilter(shape, np.ones(shape), backend=backend)
        self.response = self.filter.response(spectrum)
        self.support = mask
        smooth = zernike_basis(range(1, MODES + 1), x[None, :], y[:, None], pupil_radius)
        segments, self.parts, labels = segment_modes(mask, x, y, pupil_radius)
        self.interior_parts = labels[self.interior]
        self.modes = np.concatenate([smooth, segments])
        # Modes without slope (the constant, the segments' pistons) are not in the start's fit.
        self.sloped = np.ones(len(self.modes), dtype=bool)
        self.sloped[0] = False
        self.sloped[len(smooth) :: 3] = False
        self.usable = self.interior.sum() >= 4 * len(self.modes)
        if not self.usable:
            return
        # Per frame the phase is needed on the support alone: the modes there, one matrix.
        self.on_support = np.ascontiguousarray(self.modes[:, mask])
        self.interior_on_support = self.interior[mask]
        # The linearised model: a phase change delta of E moves the plain phase by about
        # (kappa (*) S delta) / (kappa (*) S) inside the interior.
        weight = self.average(mask)[self.interior]
        jacobian = np.stack(
            [(self.average(mask * m)[self.interior] / weight).real for m in self.modes]
        )
        self.solve_phase = LeastSquares(jacobian)
        across = self.interior[:, 1:] & self.interior[:, :-1]
        down = self.interior[1:] & self.interior[:-1]
        self.pairs = (across, down)
        differences = np.concatenate(
            [
                (self.modes[:, :, 1:] - self.modes[:, :, :-1])[:, across],
                (self.modes[:, 1:] - self.modes[:, :-1])[:, down],
            ],
            axis=1,
        )
        self.solve_slopes = LeastSquares(differences[self.sloped])

    def average(self, field: np.ndarray) -> np.ndarray:
        """``kappa (*) field``: each grid point's average of ``field`` over its disk."""
        padded = np.zeros(self.filter.shape, dtype=np.complex64)
        padded[: field.shape[0], : field.shape[1]] = field
        out = self.filter.apply(padded, self.response, project=False)
        return out[: field.shape[0], : field.shape[1]]

    def _start_pistons(self, ratio: np.ndarray, coefficients: np.ndarray) -> np.ndarray:
        """Set the constant and each part's piston to the circular mean of the start's
        residual ``ratio`` (``P conj(kappa (*) E)`` on the interior) over that part, in place;
        the ratio they leave.  A least-squares piston would split a half-wave step across
        the phase's cut at +-pi; inside ``R - r`` a part's disks see that part alone, so a
        piston multiplies the model there by its phase factor."""
        sums = np.bincount(self.interior_parts, ratio.real, self.parts + 1)
        sums = sums + 1j * np.bincount(self.interior_parts, ratio.imag, self.parts + 1)
        offsets = np.angle(sums[1:])  # labels run from 1
        coefficients[0] += offsets[0]
        first_piston = len(self.modes) - 3 * (self.parts - 1)
        coefficients[first_piston::3] += offsets[1:] - offsets[0]
        return ratio * np.exp(-1j * offsets[self.interior_parts - 1])

    def fit(self, plain: np.ndarray, noise_power: float) -> tuple[np.ndarray | None, InteriorFit]:
        """The interior's phase (radians, on :attr:`interior`; ``None`` where not used) from
        the plain estimate ``plain``, and the record; ``noise_power`` is the frame's noise
        power per lag sample, in the units of ``plain`` squared."""
        pixels = self.pixels
        modulus = np.abs(plain[self.interior])
        if not self.usable or not np.all(modulus > 0):
            return None, InteriorFit(False, math.nan, math.nan, pixels)
        noise = math.sqrt(noise_power / 2 * np.mean(modulus**-2.0)) / (2 * np.pi)
        across, down = self.pairs
        slopes = np.concatenate(
            [
                np.angle(plain[:, 1:] * plain[:, :-1].conj())[across],
                np.angle(plain[1:] * plain[:-1].conj())[down],
            ]
        )
        coefficients = np.zeros(len(self.modes))
        coefficients[self.sloped] = self.solve_slopes(slopes)
        before, inside = math.inf, plain[self.interior]
        field = np.zeros(plain.shape, dtype=np.complex64)
        for step in range(MAX_STEPS + 1):
            phase = np.einsum("i,ij->j", coefficients, self.on_support)
            field[self.support] = np.exp(1j * phase)
            ratio = inside * self.average(field)[self.interior].conj()
            if step == 0:
                ratio = self._start_pistons(ratio, coefficients)
            left = np.angle(ratio)
            error = math.sqrt(np.mean(left**2)) / (2 * np.pi)
            unexplained = math.sqrt(max(error**2 - noise**2, 0.0))
            rough = step > 0 and unexplained > ROUGH_FACTOR * UNEXPLAINED_LIMIT
            if step == MAX_STEPS or rough or before - error < SETTLED * error:
                break
            coefficients += self.solve_phase(left)
            before = error
        record = InteriorFit(unexplained <= UNEXPLAINED_LIMIT, unexplained, noise, pixels)
        if not record.used:
            return None, record
        # What the polynomial leaves, smoothed over the interior alone (texture and noise at
        # the disk's spectral zeros are not read as phase).
        residual = np.zeros(plain.shape)
        residual[self.interior] = left
        smooth = ndimage.gaussian_filter(residual, self.smoothing) / self.smoothed_weight
        return phase[self.interior_on_support] + smooth[self.interior], record


def refine_interior(solver, field: np.ndarray, plain: np.ndarray, noise_power: float) -> np.ndarray:
    """``field`` (a deconvolved map on the solver's output grid, read through its taper) with
    its interior from :class:`InteriorInversion` of ``plain`` (the plain estimate on
    ``solver.model``'s padded grid) where the phase is smooth, aligned in piston with the
    rest; the record in ``solver.last_interior``.  The inversion is built once per model,
    reference and box."""
    model, geometry, reference = solver.model, solver.grid.geometry, solver.disk_reference
    if reference is None:  # not asked for, or a reference that is not a disk
        solver.last_interior = None
        return field
    (oy, ox), (ny, nx) = model.origin, model.size
    pixel = solver.grid.sampling.pupil_pixel
    fit = solver.calibration
    fitted = fit is not None and fit.sampling == model.sampling
    # The fitted radius; the fitted centre only where the fit moved it by more than
    # CENTER_SHIFT pixels: a right header's fit moves it by 0.003 to 0.085 pixel (the suite's
    # HCIPy frames), absorbing the band model's own errors, and shifts the interior's map
    # with it (Noll 4/6/8/12: 1.7e-4 waves inside R - r at 0.015 pixel, 5.7e-5 with the
    # header's centre; the pixel-integrated frame 5.2e-4 at 0.085, 5.7e-5).
    radius = fit.radius if fitted else reference.radius
    moved = fitted and fit.shift_pixels > CENTER_SHIFT
    cx, cy = fit.center if moved else reference.center
    bx, by = geometry.baseline_vector
    whole = (round(by / pixel), round(bx / pixel))
    # The disk sampled as the model samples its reference (pixel centres, k x k sub-pixels,
    # exact areas), the band model's as exact areas: its band limit belongs to the
    # detector's sharp-band field, not to the disk a plain value averages.
    sampling = "exact" if model.sampling == "band" else model.sampling
    key = (model.origin, model.size, radius, (cx, cy), whole, sampling)
    cached = solver.interior_inversion
    if cached is None or cached[0] != key:
        mask = solver.mask[oy : oy + ny, ox : ox + nx]
        inversion = InteriorInversion(
            mask,
            solver.x[ox : ox + nx],
            solver.y[oy : oy + ny],
            pixel,
            geometry.pupil_radius,
            radius,
            disk_kernel(CircularPupil(radius, center=(cx, cy)), pixel, whole, sampling)[0],
            solver.fft_backend,
        )
        solver.interior_inversion = cached = (key, inversion)
    inversion = cached[1]
    phase, solver.last_interior = inversion.fit(plain[:ny, :nx].astype(complex), noise_power)
    if phase is None:
        return field
    box = (slice(oy, oy + ny), slice(ox, ox + nx))
    inside = field[box][inversion.interior].astype(complex)
    # The deconvolved field's own piston, so that the interior joins the rim.
    piston = np.angle(np.sum(inside * np.exp(-1j * phase)))
    refined = field.copy()
    refined[box][inversion.interior] = np.abs(inside) * np.exp(1j * (phase + piston))
    return refined
