"""The deconvolution's acceptance guard: whether a deconvolved map may replace the plain one.

:class:`AcceptanceGuard` is the part of
:class:`~tiwfs.optics.retrieval.deconvolution.DeconvolutionSolver` that judges its last
solution from the data alone (docs/methods.md §2.5) and says so in an :class:`Acceptance`.
Both maps' errors are estimated by one parametric bootstrap on the frame's own noise: the
solution ``U`` is taken for the truth, its model lobe ``A U`` plus a sample of this frame's
noise (lags of the same frame that hold noise alone, which share the lobe's noise statistics)
is a frame of known truth, and that lobe is solved again with the same weight ``tau`` and read
by the plain method.  The two maps' phase errors against ``U`` estimate the deconvolved map's
noise and regularisation error and the plain map's noise and rim blur.  The model's own error
comes from its data misfit: the part of the solution's data residual beyond the residual the
bootstrap lobe leaves (the noise floor of this fit), about :attr:`~AcceptanceGuard.misfit_gain`
waves per unit, raised inside ``R - r`` to what the two maps' difference leaves beside
plain's blur read, within the gain's measured range.  The deconvolved map is kept when its
estimated error is no larger than the plain map's over the support and, up to
:attr:`~AcceptanceGuard.inner_tolerance`, inside ``R - r``, where the plain map has no rim
error, and its model's predicted error is within the host's ``fit_trust``.  The host class
provides ``model``, ``mask``, ``inner``, ``grid``, ``solve``, ``predict``,
``relative_residual``, ``_plain`` and the ``last_*`` measures of its last solution
(``last_solution``: the lobe it solved and its field).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np

from tiwfs.optics.retrieval.instrument_model import phase_differences

#: The deconvolution's samplings of the reference (``instrument_model.SAMPLINGS``) by the
#: names its records give them; an ``oversample`` of k > 1 sub-pixels is ``"supersampled-k"``.
REFERENCE_MODELS = {1: "pixel-centre", "exact": "exact-area", "band": "band-limited"}


def reference_model_name(sampling: int | str) -> str:
    """The record's name of a kernel sampling (:data:`REFERENCE_MODELS`)."""
    return REFERENCE_MODELS.get(sampling, f"supersampled-{sampling}")


@dataclass(frozen=True)
class Acceptance:
    """The guard's verdict on one deconvolved map, and what it read.

    Attributes
    ----------
    kept : bool
        Whether the deconvolved map was returned (else the plain map was).
    reason : str
        Why, in words.
    data_residual, plain_residual : float
        ``||A U - L|| / ||L||`` of the deconvolved field and of the plain estimate in the
        solver's model.
    noise_residual : float
        ``sqrt(noise power / lobe power)``: the frame's noise per lag sample, relative to the
        lobe (about ``1e-6`` on a noiseless single-precision frame).
    noise_floor : float
        The relative data residual that the noise and the regularisation alone leave in this
        fit: the bootstrap lobe's (0 for a frame without noise above the rounding floor).
    misfit : float
        The part of ``data_residual`` beyond ``noise_floor`` (0 when not significant): the
        model's misfit of this frame.
    deconvolved_error, plain_error : tuple of float
        Estimated RMS phase errors (waves, piston removed) over the support and inside
        ``R - r`` of the deconvolved map (bootstrap and misfit) and of the plain map.
    inner_tolerance : float
        Waves by which the deconvolved map may exceed the plain map's error inside ``R - r``.
    rule : str
        The regularisation rule that set ``tau`` (``"wiener"``, ``"discrepancy"`` or
        ``"fixed"``; ``regularization="auto"`` records its choice, which may also be
        ``"middle"``, the geometric mean of those two weights).
    estimated : bool
        False where the guard has no measure of the deconvolved map's error: a frame
        without noise and a misfit within the model's floor (``deconvolved_error`` then
        reads 0, which is not a measurement: the text and ``summary`` say "not estimated").
    reference_model : str
        The model of the instrument the deconvolution solved in, one of
        :data:`REFERENCE_MODELS`' names: ``"pixel-centre"`` (a pupil drawn on the pupil grid),
        ``"exact-area"`` (grey pixel-area edges, periodic transform), ``"band-limited"``
        (a finite detector) or, for an ``oversample`` of k sub-pixels asked for,
        ``"supersampled-k"``.
    kernel : str
        Where that model's reference disk came from: ``"header"`` (the header's centre and
        radius), ``"fitted"`` (the self-calibration's fit, ``Retrieval.calibration``) or
        ``"header, fit not kept"`` (a fit ran and did not explain the frame).
    interior : str
        What made the kept map inside ``R - r``: ``"smooth-phase inversion"``
        (:mod:`~tiwfs.optics.retrieval.interior`, where the frame's phase is smooth there),
        ``"deconvolved"``, or ``"none: plain map"`` where the guard fell back.
    interior_unexplained : float
        Waves the interior's smooth-phase fit left beyond the phase noise (``nan`` where it
        was not fitted); the inversion is used up to ``interior.UNEXPLAINED_LIMIT``.
    """

    kept: bool
    reason: str
    data_residual: float
    plain_residual: float
    noise_residual: float
    noise_floor: float
    misfit: float
    deconvolved_error: tuple[float, float]
    plain_error: tuple[float, float]
    inner_tolerance: float
    rule: str = "wiener"
    estimated: bool = True
    reference_model: str = "pixel-centre"
    kernel: str = "header"
    interior: str = "deconvolved"
    interior_unexplained: float = math.nan

    @property
    def outcome(self) -> str:
        """``"kept"`` or ``"fell back"``."""
        return "kept" if self.kept else "fell back"

    def summary(self) -> dict:
        """The verdict as JSON-ready values (the map's ``--json`` and the studies' records)."""
        return {
            "outcome": self.outcome,
            "reason": self.reason,
            "data_residual": self.data_residual,
            "plain_residual": self.plain_residual,
            "noise_residual": self.noise_residual,
            "noise_floor": self.noise_floor,
            "misfit": self.misfit,
            "deconvolved_error_waves": list(self.deconvolved_error) if self.estimated else None,
            "deconvolved_error_estimated": self.estimated,
            "plain_error_waves": list(self.plain_error),
            "inner_tolerance_waves": self.inner_tolerance,
            "regularization_rule": self.rule,
            "reference_model": self.reference_model,
            "reference_kernel": self.kernel,
            "interior": self.interior,
            "interior_unexplained_waves": (
                None if math.isnan(self.interior_unexplained) else self.interior_unexplained
            ),
        }

    def cards(self) -> dict[str, tuple[str, str]]:
        """The FITS map header's record of the model (``REFMODEL``, ``REFKERN``): name ->
        (value, comment), docs/conventions.md §8."""
        return {
            "REFMODEL": (self.reference_model, "deconvolution's reference kernel model"),
            "REFKERN": (self.kernel, "reference disk: header, fitted, or fit not kept"),
            "INTERIOR": (self.interior, "what made the map inside R - r"),
        }


class AcceptanceGuard:
    """The guard (module docstring); a base of
    :class:`~tiwfs.optics.retrieval.deconvolution.DeconvolutionSolver`."""

    #: Waves of phase error per unit of relative data misfit left by a model mismatch.
    #: Measured 5 to 18 (reference 2 % too large and 0.2 pixel off; grey edges; finite
    #: detectors; the ray-traced Fizeau layout): the median.
    misfit_gain = 7.0
    #: The top of that measured range: inside R - r the maps' difference may raise the model
    #: error up to this gain times the misfit, never beyond (:meth:`judge`).
    largest_misfit_gain = 18.0
    #: Waves RMS by which the deconvolved map may exceed the plain map's error inside R - r:
    #: below this, plain's advantage there (none of its rim blur reaches it) is too small to
    #: outweigh the deconvolution's gain on the rim (about half the lambda/300 goal).
    inner_tolerance = 2e-3
    #: Fraction of the noise floor's residual energy by which the solution's may exceed it by
    #: chance: the noise energy of one frame scatters by 9-10 % (docs/noise.md §1.3), and the
    #: bootstrap's by as much again; 0.3 is about two standard deviations of the difference.
    misfit_significance = 1.5
    #: Relative noise per lag sample below which a frame counts as noiseless: 10x the
    #: single-precision rounding of a noiseless frame's lobe (0.9e-6 to 1e-6 measured); the
    #: bootstrap then needs no solve.
    rounding_noise = 1e-5

    def _misfit(self) -> float:
        """The part of :attr:`last_fit_residual` the frame's noise does not explain (the
        model choice of ``oversample="auto"`` compares it between frames)."""
        return math.sqrt(max(self.last_fit_residual**2 - self.last_noise_residual**2, 0.0))

    def judge(self, noise: np.ndarray | None) -> Acceptance:
        """The verdict on the last :meth:`field` (module docstring).

        ``noise`` is a lobe-shaped sample of the frame's noise alone on the lobe's grid (the
        lobe source's ``noise_lobe``), ``None`` for a frame without lags of noise alone,
        taken as noiseless like its Wiener weight.
        """
        cached, self.cached_verdict = getattr(self, "cached_verdict", None), None
        if cached is not None:  # regularization="auto" judged this solution (better_rule)
            return replace(
                cached,
                data_residual=self.last_residual,
                plain_residual=self.last_plain_residual,
                rule=self.rule_used(),
                **self._model_record(cached.kept),
            )
        lobe, field = self.last_solution
        model, tau = self.model, self.last_regularization
        (oy, ox), (ny, nx) = model.origin, model.size
        box = (slice(oy, oy + ny), slice(ox, ox + nx))
        regions = (self.mask[box], self.inner[box])
        # The bootstrap lobe: the solution's model lobe, plus the frame's noise.
        synthetic = self._model_lobe(field, lobe)
        clean_plain = self._plain(synthetic, model)[:ny, :nx]
        # With noise: the bootstrap's deconvolved error, the plain map's noise (the same noise
        # read by the plain method) and their covariance.
        noise_error = plain_noise = covariance = (0.0, 0.0)
        again = field
        if noise is not None and self.last_noise_residual > self.rounding_noise:
            synthetic += noise
            again, _ = self.solve(synthetic, tau, model)
            noise_map, noise_error = self._bootstrap_error(lobe, field, again, noise, regions)
            plain_noise, covariance = _noise_statistics(
                noise_map, _phase(self._plain(synthetic, model)[:ny, :nx], clean_plain), regions
            )
        floor = self.relative_residual(synthetic, again, model)
        excess = self.last_fit_residual**2 - (1 + self.misfit_significance) * floor**2
        misfit = math.sqrt(excess) if excess > 0 else 0.0
        model_error = self.misfit_gain * misfit
        deconvolved = [math.hypot(value, model_error) for value in noise_error]
        # Plain's error, twice: from the two maps' difference, |d - p|^2 = E_d^2 + E_p^2 -
        # 2 cov (noisy where the maps are alike), and from its blur of the solution's plain
        # read (A U read again) with its noise (biased by the rim within 2 r of the edge).
        difference = phase_differences(field, self._plain(lobe, model)[:ny, :nx], *regions)
        plain_read_again = self._plain(self._model_lobe(clean_plain, lobe), model)[:ny, :nx]
        blur = phase_differences(plain_read_again, clean_plain, *regions)
        # Inside R - r, where no rim biases the blur read, the same difference also gives the
        # deconvolved map's error: E_d^2 = D^2 - E_p^2 + 2 cov.  The misfit gain is one
        # number for ratios of 5 to 18, so E_d from it alone can be half the truth, and the
        # difference would then hand the shortfall to plain (frame (d) without its
        # calibration: 0.0059 estimated, 0.0094 true, plain's 0.0050 estimated as 0.0079).
        # The blur read misses part of plain's error on steps (segment pistons), so the
        # difference raises the model error only within the gain's measured range.
        inner_plain = math.hypot(blur[1], plain_noise[1])
        bound = difference[1] ** 2 - inner_plain**2 + 2 * covariance[1]
        ceiling = math.hypot(noise_error[1], self.largest_misfit_gain * misfit)
        deconvolved[1] = max(deconvolved[1], min(math.sqrt(max(bound, 0.0)), ceiling))
        deconvolved = tuple(deconvolved)
        # No noise to bootstrap and no misfit beyond the floor: nothing measured the error
        # (noiseless frames read 0 where the true error was 0.0006-0.0024 waves).
        estimated = max(noise_error) > 0 or misfit > 0
        plain_error = tuple(
            max(math.sqrt(max(d**2 - e**2 + 2 * c, 0.0)), math.hypot(b, n))
            for d, e, c, b, n in zip(
                difference, deconvolved, covariance, blur, plain_noise, strict=True
            )
        )
        # A misfit that predicts more than the self-calibration trusts (``fit_trust``) says
        # the model does not describe the frame: then its error estimate, and plain's, which
        # the maps' difference gives through it, are not to be trusted either (a 10 % band
        # frame: estimated 0.071 against plain's 0.117, true 0.14 against plain's 0.025).
        kept = (
            deconvolved[0] <= plain_error[0]
            and deconvolved[1] <= plain_error[1] + self.inner_tolerance
            and model_error <= self.fit_trust
        )
        return Acceptance(
            kept,
            self._reason(
                kept,
                deconvolved if estimated else None,
                plain_error,
                misfit,
                model_error > noise_error[0],
            ),
            self.last_residual,
            self.last_plain_residual,
            self.last_noise_residual,
            floor,
            misfit,
            deconvolved,
            plain_error,
            self.inner_tolerance,
            self.rule_used(),
            estimated,
            **self._model_record(kept),
        )

    def _bootstrap_error(
        self,
        lobe: np.ndarray,
        field: np.ndarray,
        again: np.ndarray,
        noise: np.ndarray,
        regions: tuple[np.ndarray, np.ndarray],
    ) -> tuple[np.ndarray, tuple[float, float]]:
        """The deconvolved map's noise and regularisation error by the bootstrap ``again``
        (the solve of ``A U + n``), without the noise it counts twice; and the noise's share.

        The solve is linear, ``R L`` with ``M = R A``: ``again - U = (M - I) U + R n``.  The
        first term is meant as the regularisation's error, but ``U`` is itself a noisy
        solution (``U = M x + R n_0``), so it also holds ``(M - I) R n_0``, the frame's noise
        passed through the regularisation once more: the bootstrap counted that noise twice
        (grey-edge frame, Noll 4 at 1e7 photons: ``(M - I) U`` 0.0041 waves, of which the
        noise's ``(M - I) R n`` 0.0041; estimated 0.0091, true 0.0063).  Its energy is
        estimated from the same sample, ``(M - I) R n`` (two more solves), and taken off
        ``(M - I) U``'s, never below 0: the error is ``sqrt(|R n|^2 + max(|(M - I) U|^2 -
        |(M - I) R n|^2, 0))`` per region, piston removed.  (The floor biases the estimate
        up; its target ``(M - I) M x`` misses part of the true bias ``(M - I) x`` of strongly
        damped modes, so where that bias dominates the estimate falls short: docs/methods.md
        §2.5.)  Returns the noise's phase map
        ``R n`` (waves; the plain map's noise covaries with it) and those errors.
        """
        model, tau = self.model, self.last_regularization
        # Warm starts: ``again - U = (M - I) U + R n`` lies near ``R n``, and ``M R n`` near
        # ``R n`` (benchmarks/bench_guard.py --cost: the guard's time before and after).
        noise_solution, _ = self.solve(noise, tau, model, start=again - field)
        noise_lobe = self._model_lobe(noise_solution, lobe)
        noise_resolved, _ = self.solve(noise_lobe, tau, model, start=noise_solution)
        noise_map = _phase(field + noise_solution, field)
        # One angle each, never a difference of two: where |R n| >~ |U| (grey or dark rim
        # pixels in faint frames) a difference of angles in (-1/2, 1/2] can jump a wave.
        regularized = _phase(again, field + noise_solution)
        noise_regularized = _phase(field + noise_resolved - noise_solution, field)
        errors = []
        for region in regions:
            spread, bias, counted_twice = (
                _rms(values[region]) for values in (noise_map, regularized, noise_regularized)
            )
            errors.append(math.sqrt(spread**2 + max(bias**2 - counted_twice**2, 0.0)))
        return noise_map, tuple(errors)

    def _model_record(self, kept: bool) -> dict:
        """What the last solution was computed with: its model, its kernel's source and, for a
        ``kept`` map, what made its interior."""
        fit = getattr(self, "calibration", None)
        if fit is not None and fit.sampling == self.model.sampling:
            kernel = "fitted"
        elif getattr(self, "untrusted_calibration", None) is not None:
            kernel = "header, fit not kept"
        else:
            kernel = "header"
        interior = self.last_interior
        made = "deconvolved" if interior is None else interior.name
        return {
            "reference_model": reference_model_name(self.model.sampling),
            "kernel": kernel,
            "interior": made if kept else "none: plain map",
            "interior_unexplained": math.nan if interior is None else interior.unexplained,
        }

    def rule_used(self) -> str:
        """The rule that set the last solution's ``tau`` (:attr:`Acceptance.rule`)."""
        if self.regularization == "auto":
            return getattr(self, "last_rule", "wiener")
        return self.regularization if isinstance(self.regularization, str) else "fixed"

    def _model_lobe(self, field: np.ndarray, lobe: np.ndarray) -> np.ndarray:
        """The model lobe ``A U`` of a field on the current model's box, on the grid of
        ``lobe`` and its cut, as the lobe source reads a frame."""
        source, target = self.model.data_slices
        predicted = np.zeros_like(lobe)
        predicted[source] = self.predict(field, self.model)[target]
        predicted *= self.grid.cut
        return predicted

    def _reason(self, kept, deconvolved, plain, misfit, model_dominates) -> str:
        """The verdict in words: both maps' estimated errors and what dominates the
        deconvolved map's (its model's misfit, or the noise and regularisation);
        ``deconvolved`` is ``None`` where nothing measured it (:attr:`Acceptance.estimated`)."""
        if deconvolved is None:
            mine = (
                "error not estimated (noiseless frame, its data misfit "
                f"{self.last_fit_residual:.3g} within the model's floor)"
            )
        else:
            mine = (
                f"estimated error {deconvolved[0]:.3g} waves RMS over the support and "
                f"{deconvolved[1]:.3g} inside R - r"
            )
        errors = f"{mine}, against the plain map's {plain[0]:.3g} and {plain[1]:.3g}"
        if kept:
            return f"kept: {errors} (inside R - r within {self.inner_tolerance:g} waves)"
        if model_dominates:
            cause = (
                f"its data misfit {misfit:.3g} beyond the noise floor predicts "
                f"{self.misfit_gain * misfit:.3g} waves of error: the model of the reference "
                "does not fit this frame; calibrate it "
                "(tiwfs.optics.retrieval.reference.calibration.calibrate_reference)"
            )
        else:
            cause = "the frame's noise, amplified by the deconvolution, dominates its error"
        return f"{errors}; {cause}"


def _phase(field: np.ndarray, reference: np.ndarray) -> np.ndarray:
    """The phase of ``field`` relative to ``reference``, in waves."""
    return np.angle(field * reference.conj()) / (2 * np.pi)


def _rms(values: np.ndarray) -> float:
    """The RMS of ``values`` about their mean (piston removed)."""
    return float(np.sqrt(np.mean((values - values.mean()) ** 2)))


def _noise_statistics(
    noise_map: np.ndarray, other: np.ndarray, regions: tuple[np.ndarray, np.ndarray]
) -> tuple[tuple[float, float], tuple[float, float]]:
    """Per region (piston removed): the RMS of ``other`` (the plain map's noise) and its
    covariance with ``noise_map`` (the deconvolved map's)."""
    others, covariances = [], []
    for region in regions:
        a, b = noise_map[region], other[region]
        others.append(_rms(b))
        covariances.append(float(np.mean((a - a.mean()) * (b - b.mean()))))
    return tuple(others), tuple(covariances)
