"""Design optimisation: casadi ``Opti`` + IPOPT over a design's variables, exact derivatives
through the traced rays.

:mod:`~tiwfs.analysis.optimization.models` binds named variables to a traced arm (a layout's
degrees of freedom or a prescription's fields); :mod:`~tiwfs.analysis.optimization.problem`
holds a problem (variables with bounds, an objective, constraints) and solves it;
:mod:`~tiwfs.analysis.optimization.outcome` is what every solve returns (``results.json``).
"""

__all__ = [
    "models",
    "outcome",
    "problem",
    "realign_report",
    "realign_study",
    "realignment",
    "sensor_configuration",
    "sensor_laws",
    "sensor_report",
    "sensor_study",
]
