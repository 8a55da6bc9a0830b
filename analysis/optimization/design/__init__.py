"""Design studies (``tiwfs optimize``, kind ``"design"``): a design's variables optimised for
its wavefront over a band and field points.

:mod:`~tiwfs.analysis.optimization.design.study` reads the study file;
:mod:`~tiwfs.analysis.optimization.design.solve` states and solves the problem every source
shares; by source, :mod:`~tiwfs.analysis.optimization.design.reference_lens` (with
:mod:`~tiwfs.analysis.optimization.design.achromat`, its first-order predesign, and
:mod:`~tiwfs.analysis.optimization.design.instrument`, the delay line's reach and the fringe
visibility it is constrained by, and :mod:`~tiwfs.analysis.optimization.design.retrieval`,
the sensor's retrieval error as an objective) is problem 1, the intermediate layout's achromatic
reference lens,
:mod:`~tiwfs.analysis.optimization.design.layout` a layout's degrees of freedom (``arm =
"main"`` or ``"reference"``) and :mod:`~tiwfs.analysis.optimization.design.prescription` a
``tiwfs trace`` prescription; :mod:`~tiwfs.analysis.optimization.design.report` writes their
reports and :mod:`~tiwfs.analysis.optimization.design.run` runs a study by its source.
"""

__all__ = ["achromat", "instrument", "layout", "prescription", "reference_lens", "report",
           "retrieval", "run", "solve", "study"]  # fmt: skip
