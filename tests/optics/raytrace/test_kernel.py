"""The compiled kernel (numba) against the namespace code on numpy arrays, ray for ray.

Every kind of surface and step the kernel has a branch for: conic mirrors with an annular
obscuration (Hubble), refraction with total internal reflection, an asphere, tilted and
decentred surfaces (rotation steps), a fold, a rectangular aperture, misses; recorded paths.
Conic systems must trace to the same bits; aspheres (whose powers numba and numpy may round
differently) to 1e-12 relative.  And the fallbacks: no numba, a casadi symbol.
"""

import dataclasses
import math
from importlib.resources import files

import numpy as np
import pytest

from tiwfs.optics.raytrace import kernel as kernel_package
from tiwfs.optics.raytrace.files.prescription import load_prescription
from tiwfs.optics.raytrace.kernel import compiled as kernel
from tiwfs.optics.raytrace.launch import launch
from tiwfs.optics.raytrace.surfaces import RectangularAperture, Shape
from tiwfs.optics.raytrace.system import KERNEL_RAYS, CoordinateBreak, OpticalSystem, Surface

from .systems import WATER_LIKE, singlet, two_mirror

pytest.importorskip("numba")

HUBBLE = files("tiwfs.optics.raytrace") / "examples" / "hubble.toml"


def folded_asphere() -> OpticalSystem:
    """A tilted asphere behind a decenter, a fold mirror with a rectangular aperture, and a
    glass block whose steep exit face totally reflects the outer rays."""
    return OpticalSystem(
        (
            Surface(
                Shape.from_radius(0.4, -0.5, (2e-3, -4e-2)),
                0.03,
                WATER_LIKE,
                stop=True,
                tilt=(0.01, -0.02, 0.0),
                decenter=(0.001, -0.002, 0.0),
            ),
            Surface(Shape.from_radius(-0.04), 0.2, name="back"),
            CoordinateBreak(decenter=(0.0, 0.003, 0.0)),
            Surface(
                Shape(),
                -0.1,
                mirror=True,
                tilt=(math.radians(20.0), 0.0, 0.0),
                after="fold",
                aperture=RectangularAperture(0.011, 0.02),
            ),
            Surface(Shape.from_radius(-0.05), -0.01, WATER_LIKE),
            Surface(Shape(), -0.05, tilt=(math.radians(43), 0.0, 0.0)),
            Surface(name="image"),
        ),
        0.05,
        (550e-9,),
    )


def pupil_rays(system: OpticalSystem, count: int = 4000, reach: float = 1.3):
    """Seeded points over ``reach`` times the entrance pupil: some miss or are vignetted."""
    rng = np.random.default_rng(7)
    radius = reach * system.entrance_pupil_diameter / 2
    return rng.uniform(-radius, radius, (2, count))


def traces(system, field=(0.0, 0.0), **options):
    x, y = pupil_rays(system)
    return [launch(system, x, y, field, engine=e, **options) for e in ("numba", "numpy")]


def flat_outputs(result) -> list[np.ndarray]:
    return [*result.position, *result.direction, result.opl, result.valid, result.failure]


@pytest.mark.parametrize(
    "system, field",
    [
        (load_prescription(HUBBLE), (0.0, 0.0)),
        (load_prescription(HUBBLE), (0.0, math.radians(0.1))),
        (two_mirror(-2.0, -1.0, -0.8, -3.0, 0.7, 1.0, 0.5, obscuration=0.1), (0.01, 0.0)),
        (singlet(0.05, -0.05, 0.01, WATER_LIKE, 0.04), (0.0, 0.02)),
    ],
)
def test_conic_systems_trace_to_the_same_bits(system, field):
    fast, plain = traces(system, field, record=True)
    assert (fast.engine, plain.engine) == ("numba", "numpy")
    for a, b in zip(flat_outputs(fast), flat_outputs(plain), strict=True):
        np.testing.assert_array_equal(a, b)
    np.testing.assert_array_equal(fast.failed_at, plain.failed_at)
    for a, b in zip(fast.path, plain.path, strict=True):
        np.testing.assert_array_equal(np.array(a), np.array(b))
    assert 0 < fast.valid.mean() < 1  # some rays fail: the bookkeeping is exercised


def test_tilted_asphere_fold_and_total_reflection_agree_to_rounding():
    fast, plain = traces(folded_asphere(), (0.003, -0.002), record=True)
    np.testing.assert_array_equal(fast.failure, plain.failure)
    np.testing.assert_array_equal(fast.failed_at, plain.failed_at)
    # Every failure kind and survivors: each branch of the kernel ran.
    codes = set(np.unique(fast.failure))
    assert codes == {0, 1, 2, 3}, codes
    assert fast.valid.sum() > 50
    ok = fast.valid
    for a, b in zip(flat_outputs(fast)[:7], flat_outputs(plain)[:7], strict=True):
        np.testing.assert_allclose(a[ok], b[ok], rtol=1e-12, atol=1e-15)


def test_a_block_that_asks_gets_the_kernel_for_small_bundles_too_to_the_same_bits():
    system = load_prescription(HUBBLE)
    x, y = pupil_rays(system, 100)
    plain = launch(system, x, y)
    assert plain.engine == "numpy"
    with kernel_package.kernel_for_every_bundle():
        assert kernel_package.every_bundle()
        fast = launch(system, x, y)
        chief = launch(system, np.zeros(1), np.zeros(1), apertures=False)
    assert not kernel_package.every_bundle()
    assert fast.engine == "numba" and chief.engine == "numba"
    for a, b in zip(flat_outputs(fast), flat_outputs(plain), strict=True):
        np.testing.assert_array_equal(a, b)
    assert launch(system, x, y).engine == "numpy"


def test_auto_takes_the_kernel_for_large_bundles_only_and_says_so(monkeypatch):
    system = load_prescription(HUBBLE)
    x, y = pupil_rays(system, KERNEL_RAYS)
    assert launch(system, x, y).engine == "numba"
    assert launch(system, x[:-1], y[:-1]).engine == "numpy"
    expected = launch(system, x, y, engine="numpy")
    # Without numba (or its JIT) the numpy engine traces the large bundle too.
    monkeypatch.setattr(kernel_package, "_STATE", {"failure": ImportError("numba")})
    fallback = launch(system, x, y)
    assert fallback.engine == "numpy"
    for a, b in zip(flat_outputs(fallback), flat_outputs(expected), strict=True):
        np.testing.assert_array_equal(a, b)
    with pytest.raises(ValueError, match="engine 'numba' needs numba"):
        launch(system, x, y, engine="numba")


def test_a_symbolic_parameter_keeps_the_namespace_code():
    casadi = pytest.importorskip("casadi")
    curvature = casadi.SX.sym("c")
    system = singlet(0.05, -0.05, 0.01, WATER_LIKE, 0.04)
    symbolic = system.replace_surface(0, shape=Shape(curvature))
    media = symbolic.media(symbolic.wavelengths[0])
    assert kernel.system_tables(symbolic, media) is None
    ray = symbolic.trace((0.001, 0.0, 0.0), (0.0, 0.0, 1.0), ns=_casadi_namespace())
    assert ray.engine == "casadi"


def _casadi_namespace():
    from tiwfs.optics.raytrace.namespace import casadi_namespace

    return casadi_namespace()


def test_an_unknown_engine_is_named():
    system = load_prescription(HUBBLE)
    with pytest.raises(ValueError, match="engine must be 'auto', 'numba' or 'numpy', got 'gpu'"):
        launch(system, [0.0], [0.0], engine="gpu")


def test_surfaces_the_kernel_does_not_know_go_to_the_numpy_engine():
    # A grating and a toroid (added to the engine after the kernel): engine="auto" on a
    # kernel-sized bundle traces them with the numpy engine, ray for ray, and says so.
    from tiwfs.optics.raytrace.materials import ConstantIndex
    from tiwfs.optics.raytrace.surfaces import Grating
    from tiwfs.optics.raytrace.toroid import Toroid

    grating = Surface(Shape(), 0.05, ConstantIndex(1.0), stop=True, grating=Grating(2e5, 1))
    toroid = Surface(Toroid(2.0, 0.0, (), 0.5), 0.05, WATER_LIKE, stop=True)
    for first in (grating, toroid):
        system = OpticalSystem((first, Surface(medium=first.medium)), 0.01, (550e-9,))
        assert kernel.system_tables(system, system.media(550e-9)) is None
        side = np.linspace(-4e-3, 4e-3, int(math.isqrt(KERNEL_RAYS)) + 1)
        x, y = np.meshgrid(side, side)
        auto = launch(system, x, y, (0.0, 0.01), engine="auto")
        numpy_engine = launch(system, x, y, (0.0, 0.01), engine="numpy")
        assert auto.engine == "numpy"
        assert np.array_equal(auto.opl, numpy_engine.opl, equal_nan=True)


def test_a_surface_the_kernel_does_not_implement_goes_to_the_numpy_engine():
    """A shape subclass (a kind of surface the kernel knows nothing of) or a surface field
    beyond those it implements must never be traced as a plain conic."""

    @dataclasses.dataclass(frozen=True)
    class Bent(Shape):
        def sag(self, x, y, ns=None):
            return super().sag(x, y) + 1e-4 * x

    @dataclasses.dataclass(frozen=True)
    class Ruled(Surface):
        grooves: float = 0.0

    system = load_prescription(HUBBLE)
    x, y = pupil_rays(system, KERNEL_RAYS)
    bent = system.replace_surface(0, shape=Bent(*dataclasses.astuple(system.surfaces[0].shape)))
    assert launch(bent, x, y).engine == "numpy"
    elements = list(system.elements)
    elements[0] = Ruled(**{f.name: getattr(elements[0], f.name)
                           for f in dataclasses.fields(Surface)}, grooves=1e5)  # fmt: skip
    assert launch(dataclasses.replace(system, elements=tuple(elements)), x, y).engine == "numpy"
    # The same subclass left at its defaults is a plain surface: the kernel may trace it.
    elements[0] = dataclasses.replace(elements[0], grooves=0.0)
    assert launch(dataclasses.replace(system, elements=tuple(elements)), x, y).engine == "numba"
