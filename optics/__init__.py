"""The Fourier engine of the telescope-interferometer wavefront sensor (Henault 2005).

One job: frames from pupils and frames back to wavefront errors, in SI units.

- Pupils and frames: :mod:`~tiwfs.optics.grid` (the pupil grid), :mod:`~tiwfs.optics.sampling`
  (geometry and focal sampling), :mod:`~tiwfs.optics.apertures` and
  :mod:`~tiwfs.optics.support` (the main pupil's support), :mod:`~tiwfs.optics.zernike`,
  :mod:`~tiwfs.optics.screens`.
- The forward model: :mod:`~tiwfs.optics.imaging` samples the two arms (eq. 1) and
  :mod:`~tiwfs.optics.forward` turns them into frames (spectrum from
  :mod:`~tiwfs.optics.spectrum`, source extent and photons from :mod:`~tiwfs.optics.source`,
  the detector from :mod:`~tiwfs.optics.detector`, phase steps), by the transforms of
  :mod:`~tiwfs.optics.fourier`.
- Retrieval, which sees only frames and the known geometry: :mod:`~tiwfs.optics.retrieval`
  composes a lobe source (:mod:`~tiwfs.optics.lobe_sources`: one frame, or a phase-stepped
  set, :mod:`~tiwfs.optics.phase_shift`) with a solver (plain, or
  :mod:`~tiwfs.optics.deconvolution`) under one :mod:`~tiwfs.optics.retrieval_options`;
  :mod:`~tiwfs.optics.unwrap`, :mod:`~tiwfs.optics.calibration` (the reference fitted to a
  frame) and :mod:`~tiwfs.optics.two_wavelength` (segment pistons beyond half a wave).
- Focal-plane sensing of a single pupil, for comparison: :mod:`~tiwfs.optics.focal_plane` (its
  image) and :mod:`~tiwfs.optics.phase_retrieval` (Gerchberg-Saxton, phase diversity).
- The Shack-Hartmann sensor it is compared with: :mod:`~tiwfs.optics.shack_hartmann` (lenslet
  array and geometry), :mod:`~tiwfs.optics.shack_hartmann_spots` (spots through the detector),
  :mod:`~tiwfs.optics.centroiding` and :mod:`~tiwfs.optics.slope_reconstruction` (zonal and
  modal).
- Evaluation against a known truth (never used by a retriever): :mod:`~tiwfs.optics.metrics`
  and :mod:`~tiwfs.optics.truth`.
- Files: :mod:`~tiwfs.optics.fits_io` (frames, cubes, WFE maps; cards in
  :mod:`~tiwfs.optics.fits_header`) and :mod:`~tiwfs.optics.toml_input`; the sequential ray
  tracer in :mod:`tiwfs.optics.raytrace`.

Nothing here imports :mod:`tiwfs.configurations` or :mod:`tiwfs.analysis`
(tests/test_dependencies.py checks).  The names below are re-exported lazily (PEP 562, through
``lazy_loader``): ``from tiwfs.optics import Retriever`` imports :mod:`tiwfs.optics.retrieval`
on first use, so that importing one light module of the package (``tiwfs --help`` reads
:mod:`tiwfs.optics.unwrap_methods`) does not load scipy and scikit-image.
"""

import lazy_loader

__getattr__, __dir__, __all__ = lazy_loader.attach(
    __name__,
    submod_attrs={
        "apertures": ["Aperture", "CircularPupil", "HexSegmentedPupil"],
        "atomic_files": ["replace_atomically", "write_text_atomically"],
        "calibration": ["ReferenceCalibration", "calibrate_reference", "estimate_reference_tilt"],
        "centroiding": ["Slopes", "measure_slopes"],
        "deconvolution": ["DeconvolutionSolver"],
        "detector": ["Detector", "Exposure"],
        "fits_io": [
            "FitsKeywordError",
            "WfeMap",
            "read_frame",
            "read_frame_cube",
            "read_wfe",
            "write_frame",
            "write_frame_cube",
            "write_wfe",
        ],
        "focal_plane": ["FocalPlane", "defocus_phase", "focal_image"],
        "forward": ["CroppedPupil", "ForwardModel"],
        "frame": ["Frame"],
        "grid": ["PupilGrid"],
        "imaging": ["TwoArmPupil", "polychromatic_psf", "propagator", "psf", "two_arm_pupil"],
        "metrics": ["Comparison", "compare", "ptv", "remove_piston", "remove_tilt", "rms"],
        "lobe_sources": ["FrameLobe", "LobeGrid", "PhaseSteppedLobe"],
        "phase_retrieval": ["FocalRetrieval", "error_reduction", "phase_diversity"],
        "phase_shift": ["design_matrix", "phase_shift_weights"],
        "retrieval": ["METHODS", "PlainSolver", "Retrieval", "Retriever"],
        "retrieval_options": ["RetrievalOptions"],
        "sampling": ["Geometry", "Sampling"],
        "screens": ["phase_screen"],
        "shack_hartmann": ["LensletArray", "LensletGeometry"],
        "shack_hartmann_spots": ["expose_spots"],
        "slope_reconstruction": ["SouthwellReconstructor", "ZernikeReconstructor"],
        "source": ["BANDS", "UniformDisk", "photon_rate", "photons_per_frame"],
        "spectrum": ["Spectrum"],
        "support": ["PupilSupport"],
        "truth": ["align_whole_waves", "compare_to_truth", "on_retrieval_grid"],
        "two_wavelength": [
            "synthetic_wavelength",
            "two_wavelength_estimate",
        ],
        "unwrap": ["unwrap_least_squares", "unwrap_quality", "wrap_phase"],
        "unwrap_methods": ["UNWRAP_METHODS"],
        "zernike": ["noll_to_nm", "synthesize", "zernike_basis"],
    },
)
