"""The pieces every ``tiwfs optimize`` study kind shares.

:mod:`~tiwfs.analysis.optimization.solver.models` binds named variables to a traced arm (a
layout's degrees of freedom or a prescription's fields);
:mod:`~tiwfs.analysis.optimization.solver.quantities` are what objectives and constraints use;
:mod:`~tiwfs.analysis.optimization.solver.problem` holds a problem (variables with bounds, an
objective, constraints) and solves it with IPOPT or the Gauss-Newton SQP of
:mod:`~tiwfs.analysis.optimization.solver.gauss_newton` (or scipy, for comparison:
:mod:`~tiwfs.analysis.optimization.solver.scipy_driver`), all on the scaled program of
:mod:`~tiwfs.analysis.optimization.solver.nlp`;
:mod:`~tiwfs.analysis.optimization.solver.outcome` is what every solve returns
(``results.json``); :mod:`~tiwfs.analysis.optimization.solver.report` writes every kind's
``report.html``; :mod:`~tiwfs.analysis.optimization.solver.study_file` reads a study file's
top level and :mod:`~tiwfs.analysis.optimization.solver.perturbation` writes an optimised
state as a design's ``[perturbation]``; :mod:`~tiwfs.analysis.optimization.solver.starts`
puts a study's independent solves on the study runner.  Nothing here imports a study kind.
"""

__all__ = [
    "gauss_newton",
    "models",
    "nlp",
    "outcome",
    "perturbation",
    "problem",
    "quantities",
    "report",
    "scipy_driver",
    "starts",
    "study_file",
]
