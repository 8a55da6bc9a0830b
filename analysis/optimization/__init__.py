"""Design optimisation: casadi ``Opti`` + IPOPT over a design's variables, exact derivatives
through the traced rays (``tiwfs optimize``).

:mod:`~tiwfs.analysis.optimization.models` binds named variables to a traced arm (a layout's
degrees of freedom or a prescription's fields); :mod:`~tiwfs.analysis.optimization.quantities`
are what objectives and constraints use; :mod:`~tiwfs.analysis.optimization.problem` holds a
problem (variables with bounds, an objective, constraints) and solves it;
:mod:`~tiwfs.analysis.optimization.outcome` is what every solve returns (``results.json``);
:mod:`~tiwfs.analysis.optimization.study` reads ``optimize.toml``;
:mod:`~tiwfs.analysis.optimization.report` writes every kind's ``report.html``;
:mod:`~tiwfs.analysis.optimization.achromat` and :mod:`~tiwfs.analysis.optimization.design`
are problem 1 (the achromatic reference lens, study kind ``"design"``),
:mod:`~tiwfs.analysis.optimization.layout_design` the design studies on a layout's degrees of
freedom (``arm = "main"`` or ``"reference"``),
:mod:`~tiwfs.analysis.optimization.prescription_design` those of a ``tiwfs trace``
prescription (``prescription = ...``); the ``sensor_*``
modules problem 2 (kind ``"sensor"``) and ``realignment``, ``realign_*`` problem 3 (kind
``"realign"``).
"""

__all__ = [
    "achromat",
    "design",
    "layout_design",
    "models",
    "outcome",
    "prescription_design",
    "problem",
    "quantities",
    "realign_report",
    "realign_study",
    "realignment",
    "report",
    "sensor_configuration",
    "sensor_laws",
    "sensor_report",
    "sensor_study",
    "study",
]
