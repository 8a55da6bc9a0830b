"""The arms of a layout as drawn, all their elements in one scene, and its GLB/STL export.

Each arm's beam pierces the other arms' aperture-less mirrors where it crosses them; an
element two arms share (the common detector) is kept once.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import trimesh

from tiwfs.configurations.geometry3d.footprints import beam_segments
from tiwfs.configurations.geometry3d.meshes import element_meshes
from tiwfs.configurations.geometry3d.solids import coincide
from tiwfs.configurations.layout import TwoArms
from tiwfs.optics.raytrace.launch import launch
from tiwfs.optics.raytrace.object_space import field_direction
from tiwfs.optics.raytrace.system import OpticalSystem


@dataclass(frozen=True)
class Arm:
    """One arm of a layout as drawn: its system and the part of its entrance pupil used.

    Parameters
    ----------
    name : str
        Prefix of its elements' names (``"main"`` gives ``"main/M1"``).
    system : OpticalSystem
    pupil_center : tuple of float
        ``(x, y)`` the arm's rays are launched around, metres.
    pupil_radius : float, optional
        Beam radius there, metres; default half the system's entrance pupil diameter.
    support : callable, optional
        ``support(x, y)`` true where the pupil transmits, ``(x, y)`` taken from
        ``pupil_center`` (a central obscuration, spiders); drawn rays elsewhere are left out.
    """

    name: str
    system: OpticalSystem
    pupil_center: tuple[float, float] = (0.0, 0.0)
    pupil_radius: float | None = None
    support: Callable[[np.ndarray, np.ndarray], np.ndarray] | None = None

    @property
    def radius(self) -> float:
        """Beam radius in the entrance pupil, metres."""
        if self.pupil_radius is None:
            return self.system.entrance_pupil_diameter / 2
        return self.pupil_radius


def layout_arms(arms: TwoArms | Sequence[Arm]) -> list[Arm]:
    """The arms to draw: a :class:`TwoArms` as ``main`` and ``reference``, or arms as given."""
    if not isinstance(arms, TwoArms):
        return list(arms)
    geometry = arms.geometry
    return [
        Arm("main", arms.main, (0.0, 0.0), geometry.pupil_radius, arms.main_support.inside),
        Arm("reference", arms.reference, arms.reference_center, geometry.reference_radius),
    ]


def layout_scene(
    arms: TwoArms | Sequence[Arm], extra: Mapping[str, trimesh.Trimesh] | None = None
) -> trimesh.Scene:
    """All elements of all arms (and ``extra`` meshes, such as a fibre) in one scene.

    Each arm's beam pierces the other arms' aperture-less mirrors where it crosses them.  An
    element that coincides with one already drawn (the common detector of two arms) is kept
    once, under the first arm's name.  Geometry and node names are the element names.

    Raises
    ------
    ValueError
        If an ``extra`` name is already an element's.
    """
    meshes = _layout_meshes(layout_arms(arms))
    for name, mesh in (extra or {}).items():
        if name in meshes:
            raise ValueError(f"extra mesh name {name!r} is already an element of the layout")
        meshes[name] = mesh
    scene = trimesh.Scene()
    for name, mesh in meshes.items():
        scene.add_geometry(mesh, node_name=name, geom_name=name)
    return scene


def export_layout(
    arms: TwoArms | Sequence[Arm],
    path: str | Path,
    extra: Mapping[str, trimesh.Trimesh] | None = None,
) -> Path:
    """Write the layout's scene as GLB (named meshes) or STL (one merged solid), by suffix.

    Raises
    ------
    ValueError
        For another suffix.
    """
    path = Path(path)
    suffix = path.suffix.lower()
    if suffix not in (".glb", ".stl"):
        raise ValueError(f"export to .glb or .stl, got {path.name!r}")
    scene = layout_scene(arms, extra)
    if suffix == ".glb":
        scene.export(path)
    else:
        # STL holds one unnamed triangle soup: the elements are merged.
        trimesh.util.concatenate(list(scene.geometry.values())).export(path)
    return path


#: Where the ray fan crosses the pupil, tried in order: ``y`` over the beam radius.  The
#: first line the support lets rays through is drawn (a spider vane along x blocks y = 0).
FAN_LINES = (0.0, 0.1, 0.2, 0.3)


def ray_paths(arm: Arm, count: int) -> np.ndarray:
    """Global polylines of a fan of ``count`` rays across the arm's pupil along ``x``.

    The fan lies on the pupil's x axis, or on the first line of :data:`FAN_LINES` beside it
    that the arm's ``support`` does not block whole.  Each ray starts before every surface of
    the arm along the incoming beam (so that it is seen to enter past a secondary mirror) and
    ends on the image surface.  Rays outside the ``support`` or failing in the trace are left
    out.

    Returns
    -------
    ndarray
        ``(rays, surfaces + 1, 3)``.

    Raises
    ------
    ValueError
        If no ray of the fan gets through.
    """
    offsets = np.linspace(-0.95, 0.95, count) * arm.radius
    keep, across = np.ones(count, dtype=bool), np.zeros_like(offsets)
    if arm.support is not None:
        for fraction in FAN_LINES:
            across = np.full_like(offsets, fraction * arm.radius)
            keep = arm.support(offsets, across)
            if keep.any():
                break
    result = launch(
        arm.system, arm.pupil_center[0] + offsets, arm.pupil_center[1] + across, record=True
    )
    keep = keep & result.valid
    if not keep.any():
        raise ValueError(f"no ray of the {arm.name!r} fan gets through its system")
    hits = np.stack([np.asarray(p, dtype=float) for p in result.path])[:, :, keep]
    direction = np.array(field_direction((0.0, 0.0)))
    origins = np.array([frame.origin for frame in arm.system.frames], dtype=float)
    behind = float(np.max((hits[0].mean(axis=1) - origins) @ direction, initial=0.0))
    span = float(np.linalg.norm(np.ptp(hits.transpose(1, 0, 2).reshape(3, -1), axis=1)))
    start = hits[0] - (behind + 0.2 * span) * direction[:, None]
    return np.concatenate([start[None], hits]).transpose(2, 0, 1)


def _layout_meshes(views: Sequence[Arm]) -> dict[str, trimesh.Trimesh]:
    """Element meshes of every arm, coincident elements kept once (:func:`layout_scene`)."""
    beams = [beam_segments(v.system, v.pupil_center, v.radius) for v in views]
    # One detector size for every arm, so that a detector the arms share coincides.
    detector = 0.1 * max(v.radius for v in views)
    meshes: dict[str, trimesh.Trimesh] = {}
    for k, view in enumerate(views):
        others = [piece for j, beam in enumerate(beams) if j != k for piece in beam]
        own = element_meshes(
            view.system,
            view.name,
            pupil_center=view.pupil_center,
            pupil_radius=view.radius,
            crossing=others,
            detector_half_width=detector,
        )
        for name, mesh in own.items():
            if not any(coincide(mesh, kept) for kept in meshes.values()):
                meshes[name] = mesh
    return meshes
