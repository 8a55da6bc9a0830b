"""Design optimisation: casadi's IPOPT over a design's variables, exact derivatives
through the traced rays (``tiwfs optimize``), by study kind.

:mod:`~tiwfs.analysis.optimization.solver` holds what every kind shares (the problem and its
IPOPT call, the arm models, the quantities, the outcome, the report writer);
:mod:`~tiwfs.analysis.optimization.design` the design studies (kind ``"design"``: the
achromatic reference lens, a layout's degrees of freedom, a ``tiwfs trace`` prescription);
:mod:`~tiwfs.analysis.optimization.sensor` the sensor configuration (kind ``"sensor"``);
:mod:`~tiwfs.analysis.optimization.realign` the realignment from the sensor's measurement
(kind ``"realign"``); :mod:`~tiwfs.analysis.optimization.kinds` names the module whose
``run_study`` runs each kind.  Each kind imports the shared pieces, never another kind; the
shared pieces import no kind.
"""

__all__ = ["design", "kinds", "realign", "sensor", "solver"]
