"""The crossed-OTF wavefront sensor: from a frame (and the known geometry) to the WFE map.

It sees only what an instrument measures, never the simulation or the truth
(tests/test_dependencies.py checks).

- :mod:`.retriever` (:class:`~.retriever.Retriever`) composes a lobe source with a solver
  under one :mod:`.options` (:class:`~.options.RetrievalOptions`);
- lobe sources, :mod:`.lobe_sources`: the OTF side lobe of one frame (eq. 15, ``B > 3R + r``)
  or of a phase-stepped set (:mod:`.phase_shift`, ``B > R + r``);
- solvers: the plain estimate (eq. 17) in :mod:`.retriever`, and the rim-free deconvolution of
  eq. 15, :mod:`.deconvolution`, over the reference kernel of :mod:`.instrument_model` and the
  transforms of :mod:`.fft_plans`, with its PCG (:mod:`.conjugate_gradients`), its choice of
  the regularisation (:mod:`.regularization`), its acceptance guard (:mod:`.acceptance`) and
  its interior's smooth-phase inversion (:mod:`.interior`);
- the reference arm learnt from frames, :mod:`.reference`: the self-calibration's kernel fit
  and its report, and the calibration of a reference to a frame;
- after the solver: :mod:`.unwrap` (phase unwrapping, its methods named in
  :mod:`.unwrap_methods`) and :mod:`.two_wavelength` (segment pistons beyond half a wave).

The names below are re-exported lazily (PEP 562, through ``lazy_loader``).
"""

import lazy_loader

__getattr__, __dir__, __all__ = lazy_loader.attach(
    __name__,
    submod_attrs={
        "deconvolution": ["DeconvolutionSolver"],
        "lobe_sources": ["FrameLobe", "LobeGrid", "PhaseSteppedLobe"],
        "options": ["RetrievalOptions"],
        "phase_shift": ["design_matrix", "phase_shift_weights"],
        "reference": ["ReferenceCalibration", "calibrate_reference", "estimate_reference_tilt"],
        "retriever": ["METHODS", "PlainSolver", "Retrieval", "Retriever"],
        "two_wavelength": ["synthetic_wavelength", "two_wavelength_estimate"],
        "unwrap": ["unwrap_least_squares", "unwrap_quality", "wrap_phase"],
        "unwrap_methods": ["UNWRAP_METHODS"],
    },
)
