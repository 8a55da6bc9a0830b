"""Pictures of a layout: an off-screen 3-D render (pyvista) and a plan on the x-z plane.

Both draw every element in its kind's colour and a ray fan per arm in :data:`ARM_COLOURS`.
"""

from __future__ import annotations

import ctypes.util
import os
import sys
from collections.abc import Mapping, Sequence
from pathlib import Path

import numpy as np
import pyvista
import trimesh
from matplotlib.collections import PolyCollection
from matplotlib.figure import Figure

from tiwfs.configurations.geometry3d.scene import Arm, layout_arms, layout_scene, ray_paths
from tiwfs.configurations.geometry3d.solids import KIND_COLOURS
from tiwfs.configurations.layout import TwoArms

ARM_COLOURS = ((0.84, 0.15, 0.16), (0.12, 0.47, 0.71), (0.17, 0.63, 0.17), (0.58, 0.40, 0.74))
"""RGB (0..1) of the ray fans, one per arm in order (main red, reference blue)."""


def render_layout(
    arms: TwoArms | Sequence[Arm],
    path_png: str | Path,
    rays_per_arm: int = 11,
    extra: Mapping[str, trimesh.Trimesh] | None = None,
    window_size: tuple[int, int] = (1200, 800),
    title: str = "",
) -> Path:
    """Off-screen 3-D render (pyvista) of the elements and a ray fan per arm, saved as PNG.

    The fans cross each arm's pupil along ``x`` and start a little before the first surface
    the light meets; the arms take :data:`ARM_COLOURS` in order, named in a legend; the
    scene's bounding box, ticked in metres along x, y and z on its outer edges (off the
    rays), gives the scale; ``title`` heads the picture.  No display is needed: without one,
    the EGL (or OSMesa) window is chosen before VTK tries X (see
    :func:`_choose_offscreen_window`).
    """
    views = layout_arms(arms)
    meshes = layout_scene(views, extra).geometry
    _choose_offscreen_window()
    plotter = pyvista.Plotter(off_screen=True, window_size=list(window_size))
    try:
        plotter.set_background("white")
        for mesh in meshes.values():
            colour = KIND_COLOURS[mesh.metadata.get("kind", "mirror")]
            plotter.add_mesh(
                pyvista.PolyData.from_regular_faces(mesh.vertices, mesh.faces),
                color=colour[:3],
                opacity=colour[3] / 255,
            )
        extent = [mesh.vertices for mesh in meshes.values()]
        for view, colour in zip(views, _colours(len(views)), strict=True):
            rays = ray_paths(view, rays_per_arm)
            extent.append(rays.reshape(-1, 3))
            offsets = np.arange(rays.shape[0])[:, None] * rays.shape[1]
            cells = offsets + np.arange(rays.shape[1])[None, :]
            lines = np.hstack([np.full((rays.shape[0], 1), rays.shape[1]), cells]).ravel()
            # Unlit lines keep their exact colour, whatever the view.
            plotter.add_mesh(
                pyvista.PolyData(rays.reshape(-1, 3), lines=lines),
                color=colour,
                line_width=2,
                lighting=False,
            )
        _annotate(plotter, views, title)
        plotter.camera_position = "xz"
        plotter.camera.azimuth = -35.0
        plotter.camera.elevation = 25.0
        # Fit everything drawn (the rays too), then back off a little so that the bounds' tick
        # labels, outside the rays, are not clipped by the border or hidden by the title.
        plotter.reset_camera()
        plotter.camera.zoom(0.8)
        plotter.screenshot(str(path_png))
    finally:
        plotter.close()
    return Path(path_png)


def _annotate(plotter: pyvista.Plotter, views: Sequence[Arm], title: str) -> None:
    """A legend naming each arm's ray colour, the title, and the bounds of everything drawn
    ticked in metres on the three axes (on the box's outer edges, so off the rays)."""
    labels = [
        [f"{view.name} arm rays", colour]
        for view, colour in zip(views, _colours(len(views)), strict=True)
    ]
    plotter.add_legend(
        labels, bcolor="white", border=True, loc="upper left", size=(0.22, 0.1), face="line"
    )
    if title:
        plotter.add_text(title, position="upper_edge", font_size=12, color="black")
    plotter.show_bounds(
        xtitle="x [m]",
        ytitle="y [m]",
        ztitle="z [m]",
        location="outer",
        ticks="outside",
        color="black",
        font_size=10,
        fmt="%.2f",
    )


def _choose_offscreen_window() -> None:
    """On Linux without a display, ask VTK for its EGL window (else OSMesa) up front.

    VTK otherwise tries X first and prints an ANSI-coloured "bad X server connection" warning
    before it falls back by itself.  ``VTK_DEFAULT_OPENGL_WINDOW`` (VTK >= 9.4) is read when a
    render window is made; a value the user set is kept.
    """
    if not sys.platform.startswith("linux"):
        return
    if os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY"):
        return
    for library, window in (("EGL", "vtkEGLRenderWindow"), ("OSMesa", "vtkOSOpenGLRenderWindow")):
        if ctypes.util.find_library(library):
            os.environ.setdefault("VTK_DEFAULT_OPENGL_WINDOW", window)
            return


def plot_layout_2d(
    arms: TwoArms | Sequence[Arm],
    path_png: str | Path,
    rays_per_arm: int = 11,
    extra: Mapping[str, trimesh.Trimesh] | None = None,
) -> Path:
    """Plan of the layout projected on the x-z plane: element silhouettes and ray fans, PNG."""
    views = layout_arms(arms)
    meshes = layout_scene(views, extra).geometry
    figure = Figure(figsize=(9, 6))
    ax = figure.subplots()
    for mesh in meshes.values():
        colour = np.array(KIND_COLOURS[mesh.metadata.get("kind", "mirror")]) / 255
        # The union of the projected triangles is the element's silhouette.
        triangles = mesh.vertices[mesh.faces][:, :, [2, 0]]
        ax.add_collection(
            PolyCollection(triangles, facecolors=colour, edgecolors=colour, linewidths=0.3)
        )
    for view, colour in zip(views, _colours(len(views)), strict=True):
        rays = ray_paths(view, rays_per_arm)
        for ray in rays:
            ax.plot(ray[:, 2], ray[:, 0], color=colour, lw=1.0)
        ax.plot([], [], color=colour, label=view.name)
    ax.set_aspect("equal", adjustable="datalim")
    ax.autoscale_view()
    ax.set_xlabel("z [m]")
    ax.set_ylabel("x [m]")
    # Outside the axes: no search for a free corner (slow over many triangles), no overlap.
    ax.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0))
    figure.tight_layout()
    figure.savefig(path_png, dpi=100)
    return Path(path_png)


def _colours(count: int) -> list[tuple[float, float, float]]:
    """Ray colour of each of ``count`` arms, cycling through :data:`ARM_COLOURS`."""
    return [ARM_COLOURS[k % len(ARM_COLOURS)] for k in range(count)]
