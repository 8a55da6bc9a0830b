"""Side by side: the telescope-interferometer beside Shack-Hartmann and focal-plane retrieval.

:mod:`~tiwfs.analysis.comparison.cases` builds the wavefronts every sensor measures (Table 1's
four cases, an 18-segment pupil, a defocus ramp); :mod:`~tiwfs.analysis.comparison.sensors`
is the interface a sensor implements (``measure(case, photons, rng) -> SensorResult``), the
shared detector and the photon budget.
"""

__all__ = ["cases", "sensors", "shack_hartmann_sensor"]
