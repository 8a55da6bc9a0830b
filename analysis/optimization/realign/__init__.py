"""Realignment (``tiwfs optimize``, kind ``"realign"``, problem 3): the Fizeau layout's M2
moved back from the sensor's own measurement.

:mod:`~tiwfs.analysis.optimization.realign.study` reads the study file;
:mod:`~tiwfs.analysis.optimization.realign.measurement` is the sensor (frame, retrieval,
Zernike terms); :mod:`~tiwfs.analysis.optimization.realign.solve` the M2 motions that
reproduce a measurement and the closed loop; :mod:`~tiwfs.analysis.optimization.realign.report`
the report and :mod:`~tiwfs.analysis.optimization.realign.run` the command's entry.
"""

__all__ = ["measurement", "report", "run", "solve", "study"]
