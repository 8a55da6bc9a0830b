"""Side by side: the telescope-interferometer beside Shack-Hartmann and focal-plane retrieval.

:mod:`~tiwfs.analysis.comparison.cases` builds the wavefronts every sensor measures (Table 1's
four cases, an 18-segment pupil, a defocus ramp); :mod:`~tiwfs.analysis.comparison.sensors`
is the interface a sensor implements (``measure(case, photons, rng) -> SensorResult``), the
shared detector and the photon budget; :mod:`~tiwfs.analysis.comparison.tiwfs_sensors` and
:mod:`~tiwfs.analysis.comparison.focal_plane_sensors` are the tiwfs rows and the
Gerchberg-Saxton and phase-diversity rows; :mod:`~tiwfs.analysis.comparison.harness` runs and
scores them and :mod:`~tiwfs.analysis.comparison.report` writes what ``tiwfs compare`` prints
and saves; :mod:`~tiwfs.analysis.comparison.shack_hartmann_sensor` is the Shack-Hartmann row.
"""

__all__ = [
    "cases",
    "focal_plane_sensors",
    "harness",
    "report",
    "sensors",
    "shack_hartmann_sensor",
    "tiwfs_sensors",
]
