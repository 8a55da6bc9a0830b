"""Pupil apertures against their analytic areas and the segment numbering convention.

Conventions pinned here: coordinates in metres, arrays indexed ``[y, x]`` with the origin on
index ``n // 2``; hexagons are flat-topped (vertices on the x axis); the first ring of a
segmented pupil starts on the +y axis and turns clockwise.
"""

import math

import numpy as np
import pytest

from tiwfs.optics.pupil.apertures import (
    CircularPupil,
    HexSegmentedPupil,
    circle,
    disk_pixel_fraction,
    farther_than,
    hex_lattice_centres,
    hexagon,
    spider_clear,
    transmission,
)

N = 512
PIXEL = 0.01  # m
_COORDS = (np.arange(N) - N // 2) * PIXEL
X, Y = _COORDS[None, :], _COORDS[:, None]


def area(amplitude: np.ndarray) -> float:
    """Transmitting area (m^2) of a sampled transmission map."""
    return float(amplitude.sum()) * PIXEL**2


# --------------------------------------------------------------------------- circles


@pytest.mark.parametrize("radius", [0.6, 1.234, 2.0])
def test_hard_circle_pixel_count_matches_pi_r2(radius):
    counted = area(transmission(CircularPupil(radius), X, Y, PIXEL))
    assert counted == pytest.approx(math.pi * radius**2, rel=5e-3)


@pytest.mark.parametrize("radius", [0.6, 1.234, 2.0])
def test_grey_edges_give_the_area_much_better(radius):
    exact = math.pi * radius**2
    hard = abs(area(transmission(CircularPupil(radius), X, Y, PIXEL)) - exact)
    grey = abs(area(transmission(CircularPupil(radius), X, Y, PIXEL, oversample=8)) - exact)
    assert grey < 2e-4 * exact
    assert grey < hard / 5
    grey_map = transmission(CircularPupil(radius), X, Y, PIXEL, oversample=8)
    assert grey_map.min() >= 0 and grey_map.max() <= 1
    # Grey values appear only on the rim.
    assert np.unique(grey_map).size > 3


def test_circle_is_strict_and_centred():
    # On the rim (to 1e-12 relative, either side) is outside; a nanometre inside is inside.
    x = np.array([1.0 - 1e-9, 1.0 - 5e-13, 1.0, 1.0 + 5e-13])
    assert circle(x, np.zeros(4), 1.0).tolist() == [True, False, False, False]
    inside = circle(X, Y, 0.5, center=(0.3, -0.2))
    iy, ix = np.nonzero(inside)
    # Centroid of the sampled disk, index -> metres: [y, x] indexing, origin at n // 2.
    assert (ix.mean() - N // 2) * PIXEL == pytest.approx(0.3, abs=1e-3)
    assert (iy.mean() - N // 2) * PIXEL == pytest.approx(-0.2, abs=1e-3)


def test_a_rim_pixel_stays_outside_when_the_pixel_is_rounded():
    # A 20-pixel radius puts pixel centres on the rim; lambda F / (n p) gives the pupil pixel
    # back only to rounding (here 0.010000000000000002 for 0.01), which must not move them.
    k = np.arange(-25, 26)
    rounded = 1e-6 * 20.0 / (256 * (1e-6 * 20.0 / (256 * 0.01)))
    assert rounded != 0.01
    for pixel in (0.01, rounded):
        x, y = k[None, :] * pixel, k[:, None] * pixel
        disk = CircularPupil(20 * 0.01).inside(x, y)
        hexes = hexagon(x, y, 40 * 0.01)
        clear = spider_clear(x, y, 4, 2 * pixel)
        if pixel == 0.01:
            expected = disk, hexes, clear
        else:
            for got, want in zip((disk, hexes, clear), expected, strict=True):
                np.testing.assert_array_equal(got, want)
    # The rim pixels themselves, (+-20, 0), (0, +-20), (+-12, +-16), (+-16, +-12), are out.
    assert disk.sum() == np.sum(k[None, :] ** 2 + k[:, None] ** 2 < 400)


def four_neighbours(mask: np.ndarray) -> np.ndarray:
    """How many of each pixel's four edge neighbours are in ``mask``."""
    padded = np.pad(mask, 1).astype(int)
    return padded[:-2, 1:-1] + padded[2:, 1:-1] + padded[1:-1, :-2] + padded[1:-1, 2:]


@pytest.mark.parametrize("radius_px", [20, 31, 49, 64])
def test_a_whole_pixel_radius_leaves_no_lone_pixel_and_no_notch(radius_px):
    # A pixel centred on a circle has less than half its area inside it (the disk is convex):
    # out of a pupil, clear of an obscuration. Counted in, each cardinal point of the rim
    # grows a pixel with a single neighbour, and the obscuration a one-pixel notch: the
    # spikes of issue 24 item 10 in every retrieved map.
    k = np.arange(-radius_px - 2, radius_px + 3)
    x, y = k[None, :] * PIXEL, k[:, None] * PIXEL
    obscuration_px = radius_px // 4
    pupil = CircularPupil(radius_px * PIXEL, obscuration_radius=obscuration_px * PIXEL)
    inside = pupil.inside(x, y)
    neighbours = four_neighbours(inside)
    assert neighbours[inside].min() >= 2  # no pixel hangs on by one edge
    assert neighbours[~inside & (np.hypot(x, y) < radius_px * PIXEL)].max() <= 2  # no notch
    # Each rim pixel sits on the side holding more of its area (exact overlap, 32 nodes).
    on_outer = np.isclose(np.hypot(x, y), radius_px * PIXEL, rtol=1e-12)
    on_inner = np.isclose(np.hypot(x, y), obscuration_px * PIXEL, rtol=1e-12)
    outer_fraction = disk_pixel_fraction(x, y, radius_px * PIXEL, PIXEL)
    inner_fraction = disk_pixel_fraction(x, y, obscuration_px * PIXEL, PIXEL)
    assert on_outer.sum() >= 4 and on_inner.sum() >= 4
    assert np.all(outer_fraction[on_outer] < 0.5) and not inside[on_outer].any()
    assert np.all(inner_fraction[on_inner] < 0.5) and inside[on_inner].all()


def test_annulus_area():
    pupil = CircularPupil(2.0, obscuration_radius=0.7)
    got = area(transmission(pupil, X, Y, PIXEL, oversample=4))
    assert got == pytest.approx(math.pi * (2.0**2 - 0.7**2), rel=2e-4)
    assert not pupil.inside(np.array(0.0), np.array(0.0))


@pytest.mark.parametrize("vanes", [3, 4, 6])
def test_spiders_remove_vanes_times_width_times_length(vanes):
    outer, inner, width = 2.0, 0.6, 0.05
    clear = transmission(CircularPupil(outer, inner), X, Y, PIXEL, oversample=4)
    spidered = transmission(
        CircularPupil(outer, inner, vanes, width, spider_angle=0.3), X, Y, PIXEL, oversample=4
    )
    removed = area(clear - spidered)
    # Each vane is a strip of full width w running from the obscuration to the rim.
    assert removed == pytest.approx(vanes * width * (outer - inner), rel=1e-2)
    assert np.all(spidered <= clear)


def test_spider_vane_direction():
    # One vane along angle 0 runs towards +x from the origin, not towards -x.
    clear = spider_clear(np.array([0.5, -0.5, 0.5]), np.array([0.0, 0.0, 0.1]), 1, 0.05)
    assert clear.tolist() == [False, True, True]
    clear = spider_clear(np.array([0.0, 0.0]), np.array([0.5, -0.5]), 1, 0.05, math.pi / 2)
    assert clear.tolist() == [False, True]


@pytest.mark.parametrize(
    "kwargs",
    [
        {"radius": 0.0},
        {"radius": -1.0},
        {"radius": math.nan},
        {"radius": 1.0, "obscuration_radius": 1.0},
        {"radius": 1.0, "obscuration_radius": -0.1},
        {"radius": 1.0, "spider_vanes": 3, "spider_width": 0.0},
        {"radius": 1.0, "spider_vanes": -1, "spider_width": 0.1},
    ],
)
def test_invalid_circular_pupils_raise(kwargs):
    with pytest.raises(ValueError):
        CircularPupil(**kwargs)


def test_transmission_rejects_bad_arguments():
    with pytest.raises(ValueError, match="oversample"):
        transmission(CircularPupil(1.0), X, Y, PIXEL, oversample=0)
    with pytest.raises(ValueError, match="pixel"):
        transmission(CircularPupil(1.0), X, Y, 0.0)


# --------------------------------------------------------------------------- hexagons


def test_hexagon_is_flat_topped():
    w = 0.8
    circumradius = w / math.sqrt(3)
    # Vertices on the x axis, flats facing +-y.
    points_x = np.array([circumradius - 1e-9, circumradius + 1e-6, 0.0, 0.0])
    points_y = np.array([0.0, 0.0, w / 2 - 1e-9, w / 2 + 1e-6])
    assert hexagon(points_x, points_y, w).tolist() == [True, False, True, False]


@pytest.mark.parametrize(("rings", "count"), [(1, 7), (2, 19), (3, 37)])
def test_segment_counts(rings, count):
    assert len(hex_lattice_centres(rings, 1.0)) == count == 1 + 3 * rings * (rings + 1)
    assert len(HexSegmentedPupil(rings, 0.3).centres) == count
    assert len(HexSegmentedPupil(rings, 0.3, include_centre=False).centres) == count - 1


@pytest.mark.parametrize("rings", [1, 2, 3])
@pytest.mark.parametrize("gap", [0.0, 0.02])
def test_inscribed_outer_vertex_on_the_radius(rings, gap):
    radius = 2.3
    pupil = HexSegmentedPupil.inscribed(radius, rings, gap=gap)
    # Independent vertex list: flat-topped hexagon vertices at 0, 60, ... deg around centres.
    c = pupil.flat_to_flat / math.sqrt(3)
    angles = np.deg2rad(60.0 * np.arange(6))
    vx = pupil.centres[:, 0, None] + c * np.cos(angles)
    vy = pupil.centres[:, 1, None] + c * np.sin(angles)
    assert np.hypot(vx, vy).max() == pytest.approx(radius, rel=1e-10)
    if rings == 1:
        # Closed form for one ring: the vertex at 60 deg of the segment centred on (0, P).
        p = pupil.pitch
        assert math.sqrt(c**2 + p**2 + math.sqrt(3) * p * c) == pytest.approx(radius, rel=1e-10)
    # And the sampled pupil never transmits beyond it.
    inside = pupil.inside(X, Y)
    assert np.hypot(X, Y)[inside].max() <= radius
    assert np.hypot(X, Y)[inside].max() > radius - 2 * PIXEL


def test_segment_area_and_labels():
    w, gap = 0.8, 0.02
    pupil = HexSegmentedPupil(1, w, gap=gap)
    labels = pupil.labels(X, Y)
    hex_area = math.sqrt(3) / 2 * w**2
    for k in range(7):
        assert area(labels == k) == pytest.approx(hex_area, rel=1.5e-2)
    grey = transmission(pupil, X, Y, PIXEL, oversample=4)
    assert area(grey) == pytest.approx(7 * hex_area, rel=2e-3)
    # Each centre carries its own label; the gaps between segments carry -1.
    for k, (cx, cy) in enumerate(pupil.centres):
        ix, iy = round(cx / PIXEL) + N // 2, round(cy / PIXEL) + N // 2
        assert labels[iy, ix] == k
    midpoint = pupil.centres[1] / 2  # half way to the first neighbour: in the gap
    assert pupil.labels(np.array(midpoint[0]), np.array(midpoint[1])) == -1


def test_first_ring_starts_on_plus_y_and_turns_clockwise():
    centres = hex_lattice_centres(2, 1.0)
    np.testing.assert_allclose(centres[0], [0.0, 0.0], atol=1e-15)
    np.testing.assert_allclose(centres[1], [0.0, 1.0], atol=1e-15)  # on +y
    assert centres[2][0] > 0  # then to the +x side: clockwise seen with +y up, +x right
    np.testing.assert_allclose(centres[2], [math.sqrt(3) / 2, 0.5], atol=1e-15)
    for ring, sl in [(1, slice(1, 7)), (2, slice(7, 19))]:
        angles = np.unwrap(np.arctan2(centres[sl, 1], centres[sl, 0]))
        assert angles[0] == pytest.approx(math.pi / 2)
        assert np.all(np.diff(angles) < 0)  # strictly clockwise
        radii = np.hypot(centres[sl, 0], centres[sl, 1])
        assert radii.max() == pytest.approx(ring)  # corners of ring k at k pitches
    # Neighbours sit one pitch apart.
    d = np.hypot(*(centres[:7, None, :] - centres[None, :7, :]).transpose(2, 0, 1))
    assert np.sort(d[0])[1:] == pytest.approx(np.ones(6))


def test_segment_opd_pistons_and_slopes():
    pupil = HexSegmentedPupil(1, 0.8, gap=0.02, include_centre=False)
    count = len(pupil.centres)
    piston = np.linspace(-3e-7, 2e-7, count)
    tip = np.arange(count) * 1e-7
    tilt = -np.arange(count) * 2e-7
    cx, cy = pupil.centres[:, 0], pupil.centres[:, 1]
    d = 0.05
    # At each centre: the piston; d metres along +x: + tip d; along +y: + tilt d.
    np.testing.assert_allclose(pupil.segment_opd(cx, cy, piston), piston, atol=1e-20)
    np.testing.assert_allclose(pupil.segment_opd(cx, cy, piston, tip, tilt), piston, atol=1e-20)
    np.testing.assert_allclose(
        pupil.segment_opd(cx + d, cy, piston, tip, tilt), piston + tip * d, rtol=1e-12
    )
    np.testing.assert_allclose(
        pupil.segment_opd(cx, cy + d, piston, tip, tilt), piston + tilt * d, rtol=1e-12
    )
    # Outside every segment (the removed centre, the gaps, beyond the rim): zero.
    far = pupil.segment_opd(np.array([0.0, 5.0]), np.array([0.0, 0.0]), piston + 1)
    np.testing.assert_array_equal(far, [0.0, 0.0])
    # On a grid: each segment's pixels hold its own piston.
    opd = pupil.segment_opd(X, Y, piston)
    labels = pupil.labels(X, Y)
    for k in range(count):
        np.testing.assert_array_equal(opd[labels == k], piston[k])


@pytest.mark.parametrize(
    "make",
    [
        lambda: HexSegmentedPupil(0, 1.0),
        lambda: HexSegmentedPupil(1, 0.0),
        lambda: HexSegmentedPupil(1, 1.0, gap=-0.1),
        lambda: HexSegmentedPupil.inscribed(-1.0, 1),
        lambda: HexSegmentedPupil.inscribed(1.0, 1, gap=-0.1),
        lambda: hex_lattice_centres(-1, 1.0),
        lambda: HexSegmentedPupil(1, 1.0).segment_opd(np.zeros(2), np.zeros(2), np.zeros(6)),
        lambda: HexSegmentedPupil(1, 1.0).segment_opd(
            np.zeros(2), np.zeros(2), np.zeros(7), tip=np.zeros(3)
        ),
    ],
)
def test_invalid_segmented_inputs_raise(make):
    with pytest.raises(ValueError):
        make()


def test_exact_disk_fractions_sum_to_the_disk_area_and_vary_smoothly():
    from tiwfs.optics.pupil.apertures import disk_pixel_fraction

    c = np.arange(-20, 21) * 1.0
    x, y = c[None, :], c[:, None]
    fraction = disk_pixel_fraction(x, y, 10.3, 1.0, (0.37, -0.21))
    assert fraction.sum() == pytest.approx(np.pi * 10.3**2, rel=1e-4)
    assert fraction.min() >= 0 and fraction.max() <= 1 + 1e-12
    # Unlike sub-pixel sampling, a tiny move of the centre changes the fractions a tiny bit.
    moved = disk_pixel_fraction(x, y, 10.3, 1.0, (0.37 + 1e-4, -0.21))
    change = np.abs(moved - fraction).max()
    assert 0 < change < 1e-3


def test_exact_transmission_needs_a_plain_or_obscured_circle():
    from tiwfs.optics.pupil.apertures import CircularPupil, transmission

    c = np.arange(-8, 9) * 1.0
    annulus = transmission(
        CircularPupil(6.0, obscuration_radius=2.0), c[None, :], c[:, None], 1.0, "exact"
    )
    assert annulus.sum() == pytest.approx(np.pi * (36 - 4), rel=1e-3)
    with pytest.raises(ValueError, match="exact"):
        transmission(
            CircularPupil(6.0, spider_vanes=4, spider_width=0.5),
            c[None, :],
            c[:, None],
            1.0,
            "exact",
        )


@pytest.mark.parametrize(("rings", "gap"), [(1, 0.25), (1, 4.0), (2, 0.13)])
def test_inscribed_refuses_a_gap_that_leaves_no_room_for_segments(rings, gap):
    # The outermost segment centre lies rings x (segment + gap) from the axis: with segments
    # of vanishing size it still reaches the radius R = 0.25 m once rings x gap >= R.
    with pytest.raises(ValueError, match=rf"segment gap {gap:g} m leaves no room .* below"):
        HexSegmentedPupil.inscribed(0.25, rings, gap)


def test_farther_than_erodes_a_disk_to_the_concentric_disk_and_counts_the_array_edge():
    """A disk of radius 1.2 m eroded by 0.3 m is the disk of radius 0.9 m, pixel for pixel
    (pixel-centre distances to the nearest outside pixel centre: within one pixel of the
    analytic edge); a mask filling the array keeps only what lies farther than the reach from
    the array's edge."""
    disk = circle(X, Y, 1.2)
    eroded = farther_than(disk, PIXEL, 0.3)
    assert not (eroded & ~disk).any()
    assert (eroded <= circle(X, Y, 0.9 + PIXEL)).all()
    assert (circle(X, Y, 0.9 - PIXEL) <= eroded).all()
    assert eroded.sum() == pytest.approx(math.pi * (0.9 / PIXEL) ** 2, rel=0.01)
    full = farther_than(np.ones((20, 30), dtype=bool), 1.0, 4.5)
    assert full.sum() == (20 - 2 * 4) * (30 - 2 * 4)  # rows and columns 4 to n - 5 remain
