"""Side by side: the telescope-interferometer beside Shack-Hartmann and focal-plane retrieval.

:mod:`~tiwfs.analysis.comparison.cases` builds the wavefronts every sensor measures (Table 1's
four cases, an 18-segment pupil, a defocus ramp); :mod:`~tiwfs.analysis.comparison.sensors`
is the interface a sensor implements (``measure(case, photons, rng) -> SensorResult``), the
shared detector and the photon budget; :mod:`~tiwfs.analysis.comparison.tiwfs_sensors` and
:mod:`~tiwfs.analysis.comparison.focal_plane_sensors` are the tiwfs rows and the
Gerchberg-Saxton and phase-diversity rows; :mod:`~tiwfs.analysis.comparison.harness` runs and
scores them and :mod:`~tiwfs.analysis.comparison.report` writes what ``tiwfs compare`` prints
and saves; :mod:`~tiwfs.analysis.comparison.shack_hartmann_sensor` is the Shack-Hartmann row.
:mod:`~tiwfs.analysis.comparison.independent_frames` draws frames by a path no reconstructor
models, :mod:`~tiwfs.analysis.comparison.independent_sensors` runs every row on them
(``tiwfs compare --frames fine``) and :mod:`~tiwfs.analysis.comparison.hcipy_shack_hartmann`
is the Shack-Hartmann reference row through HCIPy's optics and estimator.
"""

__all__ = [
    "cases",
    "focal_plane_sensors",
    "harness",
    "hcipy_shack_hartmann",
    "independent_frames",
    "independent_sensors",
    "report",
    "sensors",
    "shack_hartmann_sensor",
    "tiwfs_sensors",
]
