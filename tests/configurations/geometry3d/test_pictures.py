"""Pictures of a layout: the off-screen 3-D render and the x-z plan show both arms."""

import numpy as np
import pytest
from matplotlib.image import imread

from tiwfs.configurations import geometry3d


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
