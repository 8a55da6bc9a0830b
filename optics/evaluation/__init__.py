"""Evaluation against a known truth, for studies and tests (never used by a retriever).

- :mod:`.metrics` (RMS, PTV, piston and tilt removal, the difference of two maps);
- :mod:`.truth` (a true WFE put on a retrieval's grid and compared with it).

The names below are re-exported lazily (PEP 562, through ``lazy_loader``).
"""

import lazy_loader

__getattr__, __dir__, __all__ = lazy_loader.attach(
    __name__,
    submod_attrs={
        "metrics": ["Comparison", "compare", "ptv", "remove_piston", "remove_tilt", "rms"],
        "truth": ["align_whole_waves", "compare_to_truth", "on_retrieval_grid"],
    },
)
