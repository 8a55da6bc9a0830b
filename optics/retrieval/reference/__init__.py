"""The reference arm learnt from frames: what the deconvolution's kernel is, measured.

- :mod:`.kernel_fit`: the self-calibration, the reference disk's centre, radius and edge fitted
  to a retriever's first frame in a continuous model of the instrument;
- :mod:`.kernel_report`: what that fit found (:class:`~.kernel_report.KernelFit`), as
  ``Retrieval.calibration`` and ``--json`` report it;
- :mod:`.calibration`: a reference's centre, radius and tilt fitted to a calibration frame
  (:func:`~.calibration.calibrate_reference`, :func:`~.calibration.estimate_reference_tilt`).

The names below are re-exported lazily (PEP 562, through ``lazy_loader``).
"""

import lazy_loader

__getattr__, __dir__, __all__ = lazy_loader.attach(
    __name__,
    submod_attrs={
        "calibration": ["ReferenceCalibration", "calibrate_reference", "estimate_reference_tilt"],
        "kernel_fit": ["fit_kernel"],
        "kernel_report": ["KernelFit", "KernelParameters"],
    },
)
