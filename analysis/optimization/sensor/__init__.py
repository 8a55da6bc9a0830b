"""Sensor configuration (``tiwfs optimize``, kind ``"sensor"``, problem 2): ``r / R``, ``B``
and the bandwidth for a star, from error laws fitted to the Fourier engine.

:mod:`~tiwfs.analysis.optimization.sensor.study` reads the study file;
:mod:`~tiwfs.analysis.optimization.sensor.laws` sweeps the engine and fits the error laws;
:mod:`~tiwfs.analysis.optimization.sensor.solve` minimises the modelled error and checks the
optimum with the engine; :mod:`~tiwfs.analysis.optimization.sensor.report` writes the report
and :mod:`~tiwfs.analysis.optimization.sensor.run` is the command's entry.
"""

__all__ = ["laws", "report", "run", "solve", "study"]
