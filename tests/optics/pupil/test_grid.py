"""The pupil grid: the origin on index n // 2, the pixel edges and the checks."""

import numpy as np
import pytest

from tiwfs.optics.pupil.grid import PupilGrid
from tiwfs.optics.pupil.sampling import Sampling


@pytest.mark.parametrize("n", [7, 8])
def test_origin_is_on_index_n_over_2(n):
    grid = PupilGrid(n, 0.25)
    axis = grid.axis()
    assert axis[n // 2] == 0.0
    np.testing.assert_allclose(np.diff(axis), 0.25, rtol=1e-15)
    assert axis[0] == -(n // 2) * 0.25 and axis[-1] == (n - 1 - n // 2) * 0.25


def test_coordinates_are_x_along_columns_and_y_along_rows():
    grid = PupilGrid(6, 0.5)
    x, y = grid.coordinates()
    assert x.shape == (1, 6) and y.shape == (6, 1)
    xx, yy = grid.mesh()
    assert xx.shape == yy.shape == grid.shape == (6, 6)
    assert xx[2, 5] == (5 - 3) * 0.5 and yy[5, 2] == (5 - 3) * 0.5
    np.testing.assert_array_equal(xx, np.broadcast_to(x, (6, 6)))


def test_a_fractional_origin_moves_coordinate_zero():
    axis = PupilGrid(4, 1.0, origin=1.5).axis()
    np.testing.assert_array_equal(axis, [-1.5, -0.5, 0.5, 1.5])


def test_sampling_pupil_coordinates_are_the_grid_axis():
    sampling = Sampling(8, 1e-6, 2.0, 1e-5)
    grid = PupilGrid(8, sampling.pupil_pixel)
    np.testing.assert_array_equal(sampling.pupil_coordinates(), grid.axis())


def test_bounds_are_the_outer_pixel_edges():
    grid = PupilGrid(8, 0.1)
    low, high = grid.bounds
    assert low == pytest.approx(-4.5 * 0.1, rel=1e-15)
    assert high == pytest.approx(3.5 * 0.1, rel=1e-15)


def test_from_samples_spreads_the_samples_over_the_diameter():
    grid = PupilGrid.from_samples(64, 0.5, 40)
    assert grid.pixel == 0.5 / 40 and grid.n == 64 and grid.origin == 32
    with pytest.raises(ValueError, match="samples must be a finite number > 0, got 0"):
        PupilGrid.from_samples(64, 0.5, 0)


def test_a_disk_must_lie_inside_the_grid():
    grid = PupilGrid(8, 1.0)  # pixels cover [-4.5, 3.5] m
    grid.check_disk_inside("reference pupil", (2.5, -3.5), 1.0)
    message = r"reference pupil spans x = \[2\.6, 4\.6\] m, outside .* \[-4\.5, 3\.5\] m"
    with pytest.raises(ValueError, match=message):
        grid.check_disk_inside("reference pupil", (3.6, 0.0), 1.0)
    with pytest.raises(ValueError, match="spans y"):
        grid.check_disk_inside("disk", (0.0, -3.6), 1.0)


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"n": 0, "pixel": 1.0}, "n must be an integer >= 1, got 0"),
        ({"n": 4.0, "pixel": 1.0}, "n must be an integer"),
        ({"n": True, "pixel": 1.0}, "n must be an integer"),
        ({"n": 4, "pixel": 0.0}, "pixel must be a finite positive number, got 0.0"),
        ({"n": 4, "pixel": float("nan")}, "pixel must be a finite positive"),
        ({"n": 4, "pixel": 1.0, "origin": float("inf")}, "origin must be finite"),
    ],
)
def test_bad_grids_are_refused(kwargs, match):
    with pytest.raises(ValueError, match=match):
        PupilGrid(**kwargs)


def test_grids_are_values():
    assert PupilGrid(8, 0.5) == PupilGrid(8, 0.5, origin=4)
    assert hash(PupilGrid(8, 0.5)) == hash(PupilGrid(8, 0.5, 4))
    assert PupilGrid(8, 0.5) != PupilGrid(8, 0.25)
