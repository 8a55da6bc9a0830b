"""PNG figures in the style of Henault 2005 (Figures 2, 4 and 5-9); waves for display only.

Each figure is drawn on its own Agg canvas (:func:`tiwfs.analysis.reporting.canvas.agg_figure`):
files only, on machines without a display, and the caller's matplotlib backend is left alone.
"""

from __future__ import annotations

from pathlib import Path

import matplotlib as mpl
import numpy as np
import scipy.fft as sfft
from matplotlib.figure import Figure

from tiwfs.analysis.reporting.canvas import agg_figure
from tiwfs.optics.io.frame import Frame
from tiwfs.optics.retrieval.retriever import Retrieval

#: Colour of the pixels outside the support in the grey-scale maps: not a grey, so that a
#: segment at the top of the scale (white) stays visible against it.
OUTSIDE_COLOUR = "#9ecae1"


def _grey_map() -> mpl.colors.Colormap:
    """The grey colour map with NaN (outside the support) drawn in :data:`OUTSIDE_COLOUR`."""
    return mpl.colormaps["gray"].with_extremes(bad=OUTSIDE_COLOUR)


def _extent(x: np.ndarray, y: np.ndarray, scale: float) -> list[float]:
    step = x[1] - x[0]
    return [
        (x[0] - step / 2) * scale,
        (x[-1] + step / 2) * scale,
        (y[0] - step / 2) * scale,
        (y[-1] + step / 2) * scale,
    ]


def psf_figure(frame: Frame, path: Path, title: str, half_width: int = 96) -> Figure:
    """Figure 2: the fringed PSF of case ``title``, linear and logarithmic, around the
    optical axis."""
    cy, cx = (round(v) for v in frame.optical_axis)
    window = frame.data[cy - half_width : cy + half_width, cx - half_width : cx + half_width]
    window = window / window.max()
    scale = frame.pixel_pitch * 1e6  # micrometres on the detector
    coords = np.arange(-half_width, half_width) * scale
    extent = [coords[0], coords[-1], coords[0], coords[-1]]
    fig = agg_figure(figsize=(10, 4.6), layout="constrained")
    axes = fig.subplots(1, 2)
    linear = axes[0].imshow(window, origin="lower", extent=extent, cmap="gray")
    axes[0].set_title("PSF (linear, peak = 1)")
    fig.colorbar(linear, ax=axes[0], shrink=0.8)
    image = axes[1].imshow(
        np.log10(np.maximum(window, 1e-8)), origin="lower", extent=extent, cmap="gray"
    )
    axes[1].set_title("PSF (log10)")
    fig.colorbar(image, ax=axes[1], shrink=0.8)
    for ax in axes:
        ax.set_xlabel("x' (µm)")
        ax.set_ylabel("y' (µm)")
    fig.suptitle(f"{title}: PSF on the detector")
    fig.savefig(path, dpi=110)
    return fig


def mtf_figure(frame: Frame, path: Path, title: str) -> Figure:
    """Figure 4: the global MTF of case ``title`` (log scale) in pupil coordinates, lobes at
    -B, 0 and +B."""
    otf = sfft.ifft2(frame.data, workers=-1)
    mtf = np.abs(sfft.fftshift(otf))  # display only: the origin in the middle
    mtf /= mtf.max()
    coords = frame.sampling.pupil_coordinates()
    fig = agg_figure(figsize=(6.4, 5.4), layout="constrained")
    ax = fig.subplots()
    image = ax.imshow(
        np.log10(np.maximum(mtf, 1e-6)),
        origin="lower",
        extent=_extent(coords, coords, 1.0),
        cmap="viridis",
    )
    ax.set_title(f"{title}: MTF (log10), pupil coordinates")
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    fig.colorbar(image, ax=ax, shrink=0.85)
    fig.savefig(path, dpi=110)
    return fig


def strip_figure(reference: np.ndarray, retrieval: Retrieval, title: str, path: Path) -> Figure:
    """Figures 5, 7, 8, 9: reference, lobe modulus, retrieved WFE and difference map.

    Reference and retrieved maps share one colour scale; the difference has its own.  Outside
    the support is drawn in :data:`OUTSIDE_COLOUR`, not in a grey of the scale.
    """
    wave = retrieval.wavelength
    mask = retrieval.mask
    ref = np.where(mask, reference - reference[mask].mean(), np.nan) / wave
    ret = retrieval.wfe / wave
    diff = ret - ref
    diff -= np.nanmean(diff)
    low, high = np.nanmin([ref, ret]), np.nanmax([ref, ret])
    extent = _extent(retrieval.x, retrieval.y, 1e3)
    grey = _grey_map()
    panels = [
        ("(a) reference WFE (waves)", ref, dict(vmin=low, vmax=high, cmap=grey)),
        ("(b) crossed OTF lobe modulus", retrieval.modulus, dict(cmap="gray")),
        ("(c) retrieved WFE (waves)", ret, dict(vmin=low, vmax=high, cmap=grey)),
        ("(d) difference (waves)", diff, dict(cmap=grey)),
    ]
    fig = agg_figure(figsize=(17, 4.4), layout="constrained")
    axes = fig.subplots(1, 4)
    for ax, (label, data, style) in zip(axes, panels, strict=True):
        image = ax.imshow(data, origin="lower", extent=extent, **style)
        ax.set_title(label, fontsize=10)
        ax.set_xlabel("x (mm)")
        fig.colorbar(image, ax=ax, shrink=0.8)
    axes[0].set_ylabel("y (mm)")
    fig.suptitle(f"{title}  (blue: outside the pupil support)")
    fig.savefig(path, dpi=100)
    return fig


def cross_section_figure(
    reference: np.ndarray, retrieval: Retrieval, title: str, path: Path
) -> Figure:
    """Figure 6: a cross-section through the pupil centre, along x or along y.

    The cut is the centre row or the centre column, whichever crosses more pupil pixels: along
    x for a disk, along y for the paper's seven hexagons, whose x axis runs along the gaps
    between segments but whose y axis crosses three segment centres and their piston steps.
    """
    wave = retrieval.wavelength
    mask = retrieval.mask
    ref_map = np.where(mask, reference - reference[mask].mean(), np.nan) / wave
    row, column = int(np.argmin(np.abs(retrieval.y))), int(np.argmin(np.abs(retrieval.x)))
    along_y = mask[:, column].sum() > mask[row].sum()
    if along_y:
        axis, ref, ret, name = retrieval.y, ref_map[:, column], retrieval.wfe[:, column], "y"
    else:
        axis, ref, ret, name = retrieval.x, ref_map[row], retrieval.wfe[row], "x"
    ret = ret / wave
    fig = agg_figure(figsize=(8, 4.4), layout="constrained")
    ax = fig.subplots()
    position = axis * 1e3
    ax.plot(position, ref, label="reference")
    ax.plot(position, ret, "--", label="retrieved")
    ax.plot(position, ret - ref, label="difference")
    ax.set_xlabel(f"{name} (mm), cut through {'x' if along_y else 'y'} = 0")
    ax.set_ylabel("WFE (waves)")
    ax.set_title(title)
    ax.grid(alpha=0.3)
    ax.legend()
    fig.savefig(path, dpi=110)
    return fig
