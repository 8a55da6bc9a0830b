"""The same per-surface math traces casadi symbols: one symbolic ray gives the numpy numbers."""

import casadi
import numpy as np
import pytest

from tiwfs.optics.raytrace.files.prescription import load_prescription
from tiwfs.optics.raytrace.materials import CATALOGUE
from tiwfs.optics.raytrace.namespace import casadi_namespace
from tiwfs.optics.raytrace.surfaces import Shape
from tiwfs.optics.raytrace.system import OpticalSystem, Surface


def test_one_symbolic_ray_through_the_hubble_prescription_matches_numpy():
    system = load_prescription("optics/raytrace/examples/hubble.toml")
    x, y = casadi.SX.sym("x"), casadi.SX.sym("y")
    ns = casadi_namespace()
    symbolic = system.trace((x, y, 0.0), (0.0, 0.0, 1.0), ns=ns)
    outputs = [*symbolic.position, *symbolic.direction, symbolic.opl]
    function = casadi.Function("ray", [x, y], [casadi.vertcat(*outputs)])
    value = np.array(function(0.83, -0.41)).ravel()
    numeric = system.trace(
        (np.array([0.83]), np.array([-0.41]), np.zeros(1)), (np.zeros(1), np.zeros(1), np.ones(1))
    )
    expected = np.concatenate(
        [np.concatenate(numeric.position), np.concatenate(numeric.direction), numeric.opl]
    )
    # Rounding differs only in the last bits of the ~10 m path (operations are reordered).
    np.testing.assert_allclose(value, expected, rtol=1e-14, atol=1e-13)


def test_symbolic_curvature_and_glass_give_exact_derivatives():
    # A design variable (the front curvature of a lens, with an aspheric term) traced
    # symbolically: value and derivative of the image height match numpy and finite differences.
    c = casadi.SX.sym("c")
    ns = casadi_namespace()

    def lens(curvature):
        return OpticalSystem(
            (
                Surface(Shape(curvature, -0.5, (0.0, 2.0)), 0.005, CATALOGUE["N-BK7"], stop=True),
                Surface(Shape(-5.0), 0.09),
                Surface(),
            ),
            0.02,
        )

    ray = lens(c).trace((0.008, 0.0, 0.0), (0.0, 0.0, 1.0), ns=ns)
    height = casadi.Function("h", [c], [ray.position[0], casadi.jacobian(ray.position[0], c)])
    value, slope = (float(v) for v in height(20.0))

    def numeric(curvature):
        out = lens(curvature).trace(
            (np.array([0.008]), np.zeros(1), np.zeros(1)), (np.zeros(1), np.zeros(1), np.ones(1))
        )
        return float(out.position[0][0])

    assert value == pytest.approx(numeric(20.0), rel=1e-13)
    step = 1e-5
    assert slope == pytest.approx(
        (numeric(20.0 + step) - numeric(20.0 - step)) / (2 * step), rel=1e-6
    )


def test_symbolic_tilt_builds_frames_without_warnings():
    import warnings

    system = load_prescription("optics/raytrace/examples/hubble.toml")
    angle = casadi.SX.sym("a")
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        tilted = system.replace_surface(1, tilt=(angle, 0.0, 0.0))
        ray = tilted.trace((0.5, 0.0, 0.0), (0.0, 0.0, 1.0), ns=casadi_namespace())
    value = casadi.Function("y", [angle], [ray.position[1]])(1e-5)
    numeric = system.replace_surface(1, tilt=(1e-5, 0.0, 0.0)).trace(
        (np.array([0.5]), np.zeros(1), np.zeros(1)), (np.zeros(1), np.zeros(1), np.ones(1))
    )
    assert float(value) == pytest.approx(float(numeric.position[1][0]), rel=1e-12, abs=1e-15)
