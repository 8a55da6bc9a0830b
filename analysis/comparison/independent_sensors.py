"""The rows of the comparison without inverse crimes: every row's frames drawn by another path.

Each row of :func:`~tiwfs.analysis.comparison.harness.default_sensors` again, its reconstructor
unchanged, its frames drawn by :mod:`~tiwfs.analysis.comparison.independent_frames` (a 3x finer
pupil with binary edges from the aperture's geometry, 3 x 3 points integrated per detector
pixel; the Shack-Hartmann spots through the same lenslets on the fine pupil), labelled
:data:`~tiwfs.analysis.comparison.independent_frames.FINE_LABEL`; plus, when HCIPy imports,
the Shack-Hartmann reference row through HCIPy's own optics and estimator
(:mod:`~tiwfs.analysis.comparison.hcipy_shack_hartmann`).
"""

from __future__ import annotations

from dataclasses import replace

from tiwfs.analysis.comparison.focal_plane_sensors import FocalPlaneSensor, focal_plane_sensors
from tiwfs.analysis.comparison.hcipy_shack_hartmann import (
    HcipyShackHartmannSensor,
    hcipy_available,
)
from tiwfs.analysis.comparison.independent_frames import FINE_LABEL, fine_tiwfs_frames
from tiwfs.analysis.comparison.sensors import Sensor
from tiwfs.analysis.comparison.shack_hartmann_sensor import ShackHartmannSensor
from tiwfs.analysis.comparison.tiwfs_sensors import tiwfs_sensors


def independent_sensors(hcipy: bool | None = None) -> list[Sensor]:
    """Every row with independently drawn frames, then the HCIPy Shack-Hartmann row.

    Parameters
    ----------
    hcipy : bool, optional
        Include the HCIPy row; default when HCIPy imports.  ``True`` without HCIPy raises
        ``ImportError``.
    """
    tiwfs = [
        replace(s, name=s.name + FINE_LABEL, simulate=fine_tiwfs_frames) for s in tiwfs_sensors()
    ]
    shack_hartmann = [
        ShackHartmannSensor(frames="fine"),
        ShackHartmannSensor(reconstructor="modal", frames="fine"),
    ]
    focal: list[FocalPlaneSensor] = [
        replace(s, name=s.name + FINE_LABEL, frames="fine") for s in focal_plane_sensors()
    ]
    rows: list[Sensor] = [*tiwfs, *shack_hartmann, *focal]
    if hcipy is None:
        hcipy = hcipy_available()
    if hcipy:
        if not hcipy_available():
            raise ImportError("the HCIPy row needs HCIPy: pip install -e '.[test]'")
        rows.append(HcipyShackHartmannSensor())
    return rows
