"""The deconvolution's PCG against a direct dense least-squares solution of the same problem.

The truth is independent of the iteration: the operator ``A`` (the solver's lobe prediction)
is written out as a dense matrix, one column per unknown pixel, and the Tikhonov problem
``min ||A U - L||^2 + tau ||U||^2`` on the support is solved by ``numpy.linalg.lstsq``.
"""

import numpy as np
import pytest

from tiwfs.optics.propagation.imaging import psf
from tiwfs.optics.propagation.two_arm import two_arm_pupil
from tiwfs.optics.pupil.sampling import Geometry, Sampling
from tiwfs.optics.pupil.zernike import synthesize
from tiwfs.optics.retrieval.conjugate_gradients import inner_product
from tiwfs.optics.retrieval.retriever import Retriever

N, PIXEL, WAVELENGTH, FOCAL = 128, 0.01, 1e-6, 5.0
GEOMETRY = Geometry(0.08, 0.02, 0.4)  # an 8-pixel pupil radius: about 250 unknowns


def _problem(seed: int, noise: float = 0.02, **settings):
    """A small retriever's solver, its model and a lobe with added complex noise of ``noise``
    times the lobe's peak (so that the least-squares solution is not the noiseless field);
    ``settings`` replace the tight stop."""
    sampling = Sampling.from_pupil_pixel(N, WAVELENGTH, FOCAL, PIXEL)
    opd = lambda x, y: synthesize({4: 80e-9, 7: 50e-9}, x, y, GEOMETRY.pupil_radius)  # noqa: E731
    frame = psf(two_arm_pupil(N, PIXEL, GEOMETRY, main_opd=opd), sampling).astype(float)
    stop = {"tolerance": 1e-7, "max_iterations": 2000, **settings}
    retriever = Retriever(GEOMETRY, sampling, "deconvolve", oversample=1, **stop)
    lobe = retriever.lobe(frame)
    rng = np.random.default_rng(seed)
    scale = noise * np.abs(lobe).max()
    lobe = lobe + scale * (rng.standard_normal(lobe.shape) + 1j * rng.standard_normal(lobe.shape))
    lobe = (lobe * retriever.source.grid.cut).astype(np.complex64)
    return retriever.solver, lobe


def _dense_solution(solver, lobe, tau):
    model = solver.model
    ny, nx = model.size
    unknowns = np.argwhere(model.unknown[:ny, :nx].real > 0)
    columns = []
    for row, col in unknowns:
        unit = np.zeros((ny, nx), dtype=np.complex64)
        unit[row, col] = 1
        columns.append(solver.predict(unit).ravel())
    matrix = np.array(columns).T.astype(complex)
    data = solver._place(lobe, model.data_slices, model.filters.shape).ravel().astype(complex)
    stacked = np.vstack([matrix, np.sqrt(tau) * np.eye(len(unknowns))])
    rhs = np.concatenate([data, np.zeros(len(unknowns))])
    values = np.linalg.lstsq(stacked, rhs, rcond=None)[0]
    field = np.zeros((ny, nx), dtype=complex)
    field[unknowns[:, 0], unknowns[:, 1]] = values
    return field


@pytest.mark.parametrize("tau", [0.0, 1e-2])
def test_pcg_reaches_the_direct_least_squares_solution(tau):
    solver, lobe = _problem(seed=3)
    field, iterations = solver.solve(lobe, tau)
    direct = _dense_solution(solver, lobe, tau)
    assert iterations < solver.max_iterations  # stopped by its own error estimate
    # The noise does not fit the model: the weighted least squares, which differs from the
    # unweighted one by about 8 % of the field here, is not the answer.
    assert solver.last_solve_path != "weighted"
    # Single precision throughout: about 1e-6 relative is the floor.
    assert np.linalg.norm(field - direct) / np.linalg.norm(direct) < 1e-4


def test_the_weighted_solve_of_a_noiseless_lobe_is_the_least_squares_solution():
    # The default stop: the weighted solve converges, solves the normal equations too, and
    # its field is the dense least-squares solution to the tolerance's order.
    solver, lobe = _problem(seed=3, noise=0.0, tolerance=2.5e-3, max_iterations=80)
    field, iterations = solver.solve(lobe)
    direct = _dense_solution(solver, lobe, 0.0)
    assert solver.last_solve_path == "weighted"
    assert iterations < solver.weighted_cap_fraction * solver.max_iterations
    assert solver.last_weighted_residual <= solver.weighted_residual * solver.tolerance
    assert np.linalg.norm(field - direct) / np.linalg.norm(direct) < 2.5e-3
    # A fixed iteration count is PCG's, as before the weighted solve existed; so is a Wiener
    # weight that says the frame is noisy.
    solver.solve(lobe, max_iterations=5)
    assert solver.last_solve_path == "pcg"
    solver.solve(lobe, 10 * solver.weighted_max_tau)
    assert solver.last_solve_path == "pcg"


def test_pcg_stays_on_the_support():
    solver, lobe = _problem(seed=4)
    field, _ = solver.solve(lobe, 1e-3)
    ny, nx = solver.model.size
    outside = solver.model.unknown[:ny, :nx].real == 0
    assert outside.any() and not np.any(field[outside])


def test_inner_product_is_the_real_part_of_the_hermitian_product():
    rng = np.random.default_rng(5)
    a, b = (
        (rng.standard_normal((7, 9)) + 1j * rng.standard_normal((7, 9))).astype(np.complex64)
        for _ in range(2)
    )
    assert inner_product(a, b) == pytest.approx(np.vdot(a, b).real, rel=1e-5)
