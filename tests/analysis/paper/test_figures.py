"""tiwfs.analysis.paper.figures: the paper's figures of a case, as PNGs of the set sizes."""

import numpy as np
import pytest
from matplotlib.image import imread

from tiwfs.analysis.paper.cases import CASES, SEGMENT_PISTONS_WAVES, run_case, write_figures
from tiwfs.analysis.paper.figures import (
    OUTSIDE_COLOUR,
    cross_section_figure,
    mtf_figure,
    psf_figure,
    strip_figure,
)


@pytest.fixture(scope="module")
def case1_figures(tmp_path_factory):
    return write_figures(run_case(CASES[0]), tmp_path_factory.mktemp("figures"))


def test_case_figures_are_written_at_their_size(case1_figures):
    # figsize (inches) x dpi = pixels: psf 10 x 4.6 and mtf 6.4 x 5.4 at 110 dpi, the strip
    # 17 x 4.4 at 100 dpi, the cross-sections 8 x 4.4 at 110 dpi.
    expected = {"psf": (506, 1100), "mtf": (594, 704), "strip": (440, 1700)}
    expected["cross_section"] = (484, 880)
    assert [path.name for path in case1_figures] == [f"case1_{k}.png" for k in expected]
    for path, shape in zip(case1_figures, expected.values(), strict=True):
        pixels = imread(path)
        assert pixels.shape[:2] == shape
        assert pixels[..., :3].std() > 0.05  # drawn, not blank


@pytest.fixture(scope="module")
def case3(tmp_path_factory):
    """Case 3 (seven hexagons with the published pistons), retrieved, and a folder."""
    return run_case(CASES[2]), tmp_path_factory.mktemp("case3")


def test_outside_the_support_is_not_a_grey_of_the_scale(case3):
    """The +0.5 wave segment is white, the top of the grey scale: the background around it is
    drawn in OUTSIDE_COLOUR, so the segment shows (it once vanished into a white background)."""
    result, out = case3
    strip_figure(result.reference, result.retrieval, "case 3", out / "strip.png")
    pixels = (imread(out / "strip.png")[..., :3] * 255).round().astype(int)
    outside = np.array([int(OUTSIDE_COLOUR[k : k + 2], 16) for k in (1, 3, 5)])
    assert OUTSIDE_COLOUR not in ("#ffffff", "#000000")
    assert np.all(pixels == outside, axis=-1).mean() > 0.05  # three maps' surroundings


def test_case3_cut_crosses_segment_centres_and_their_piston_steps(case3):
    """The y = 0 row of the hexagons runs along the gaps; the cut goes along y through x = 0
    instead, across the central, the +y and the -y segments: pistons 0, +0.5 and -0.5 waves
    (SEGMENT_PISTONS_WAVES, the paper's values; their mean is 0)."""
    result, out = case3
    fig = cross_section_figure(result.reference, result.retrieval, "case 3", out / "cut.png")
    ax = fig.axes[0]
    assert ax.get_xlabel().startswith("y (mm)")
    reference = ax.lines[0].get_ydata()
    levels = set(np.round(reference[np.isfinite(reference)], 6))
    expected = {SEGMENT_PISTONS_WAVES[0], SEGMENT_PISTONS_WAVES[1], SEGMENT_PISTONS_WAVES[4]}
    assert levels == expected == {0.0, 0.5, -0.5}


def test_case1_cut_stays_along_x_and_both_psf_panels_have_colour_bars(tmp_path):
    """A disk's centre row and column cross as many pixels: the cut stays along x. The PSF
    figure has a colour bar beside the linear panel as well as the log one."""
    result = run_case(CASES[0])
    cut = cross_section_figure(result.reference, result.retrieval, "case 1", tmp_path / "c.png")
    assert cut.axes[0].get_xlabel().startswith("x (mm)")
    psf = psf_figure(result.frame, tmp_path / "psf.png", "Case 1: Pure defocus")
    assert len(psf.axes) == 4  # two panels, two colour bars


def test_psf_and_mtf_name_their_case_and_micrometres(tmp_path):
    # Issue 24: neither carried its case, and the PSF axes read "um".
    result = run_case(CASES[0])
    psf = psf_figure(result.frame, tmp_path / "psf.png", "Case 1: Pure defocus")
    assert psf.get_suptitle() == "Case 1: Pure defocus: PSF on the detector"
    assert {ax.get_xlabel() for ax in psf.axes[:2]} == {"x' (µm)"}
    assert {ax.get_ylabel() for ax in psf.axes[:2]} == {"y' (µm)"}
    mtf = mtf_figure(result.frame, tmp_path / "mtf.png", "Case 1: Pure defocus")
    assert mtf.axes[0].get_title().startswith("Case 1: Pure defocus: MTF")
