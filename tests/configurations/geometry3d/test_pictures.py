"""Pictures of a layout: the off-screen 3-D render and the x-z plan show both arms."""

import numpy as np
import pytest
import pyvista
from matplotlib.image import imread

from tiwfs.configurations import geometry3d
from tiwfs.configurations.geometry3d.pictures import _annotate, _choose_offscreen_window
from tiwfs.configurations.geometry3d.scene import layout_arms


def colour_pixels(image: np.ndarray, colour, tolerance: float = 0.12) -> int:
    """Pixels within ``tolerance`` of an RGB colour in every channel."""
    return int((np.abs(image[..., :3] - np.asarray(colour)) < tolerance).all(axis=-1).sum())


@pytest.mark.parametrize("draw", [geometry3d.render_layout, geometry3d.plot_layout_2d])
def test_pictures_show_both_arms_in_their_colours(arms, tmp_path, draw):
    path = draw(arms, tmp_path / "layout.png", rays_per_arm=7)
    image = imread(path)
    assert image.ndim == 3 and image.shape[0] > 100 and image.shape[1] > 100
    assert np.ptp(image[..., :3].reshape(-1, 3), axis=0).max() > 0.5  # not one colour
    main, reference = geometry3d.ARM_COLOURS[:2]
    assert colour_pixels(image, main) > 200
    assert colour_pixels(image, reference) > 200


def test_the_render_fits_the_rays_and_has_a_legend(arms, tmp_path):
    image = imread(geometry3d.render_layout(arms, tmp_path / "layout.png", rays_per_arm=7))
    # Nothing reaches the image border: the camera fits every ray (it was zoomed past them).
    border = np.concatenate([image[:3], image[-3:], image[:, :3].swapaxes(0, 1),
                             image[:, -3:].swapaxes(0, 1)], axis=1)  # fmt: skip
    assert colour_pixels(border, (1.0, 1.0, 1.0)) == border.shape[0] * border.shape[1]
    # The legend's entries are in the upper-left corner, in the arms' colours.
    corner = image[: image.shape[0] // 6, : image.shape[1] // 3]
    main, reference = geometry3d.ARM_COLOURS[:2]
    assert colour_pixels(corner, main) > 30 and colour_pixels(corner, reference) > 30


def test_the_render_has_a_title_and_its_scale_off_the_rays(arms, tmp_path):
    # Issue 24: a z ruler only, drawn over the main arm's rays, and no title.  Now the
    # bounds carry x, y and z axes in metres on their outer edges, and the title heads it.
    plain = imread(geometry3d.render_layout(arms, tmp_path / "plain.png", rays_per_arm=7))
    titled = imread(
        geometry3d.render_layout(arms, tmp_path / "titled.png", rays_per_arm=7, title="A layout")
    )
    top = slice(0, titled.shape[0] // 20), slice(titled.shape[1] // 3, 2 * titled.shape[1] // 3)
    assert colour_pixels(titled[top], (0, 0, 0), 0.3) > 50
    assert colour_pixels(plain[top], (0, 0, 0), 0.3) == 0
    _choose_offscreen_window()
    plotter = pyvista.Plotter(off_screen=True)
    try:
        plotter.add_mesh(pyvista.Sphere())
        _annotate(plotter, layout_arms(arms), "A layout")
        axes = plotter.renderer.cube_axes_actor
        assert (axes.x_title, axes.y_title, axes.z_title) == ("x [m]", "y [m]", "z [m]")
    finally:
        plotter.close()
