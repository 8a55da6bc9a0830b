"""Small systems shared by the ray-engine tests."""

from __future__ import annotations

from tiwfs.optics.raytrace.materials import ConstantIndex, Medium
from tiwfs.optics.raytrace.surfaces import CircularAperture, Shape
from tiwfs.optics.raytrace.system import OpticalSystem, Surface

WAVELENGTH = 500e-9


def mirror(radius: float, conic: float, diameter: float, image_offset: float = 0.0):
    """A single concave mirror (stop) imaging infinity on a plane at focus + ``image_offset``."""
    return OpticalSystem(
        (
            Surface(
                Shape.from_radius(radius, conic), radius / 2 + image_offset, mirror=True, stop=True
            ),
            Surface(),
        ),
        diameter,
        (WAVELENGTH,),
    )


def two_mirror(
    r1: float,
    k1: float,
    r2: float,
    k2: float,
    separation: float,
    back: float,
    diameter: float,
    obscuration: float = 0.0,
) -> OpticalSystem:
    """Cassegrain-family telescope: concave M1 (stop), convex M2 ``separation`` before it."""
    aperture = CircularAperture(diameter / 2, obscuration) if obscuration else None
    return OpticalSystem(
        (
            Surface(
                Shape.from_radius(r1, k1),
                -separation,
                mirror=True,
                stop=True,
                aperture=aperture,
                name="M1",
            ),
            Surface(Shape.from_radius(r2, k2), back, mirror=True, name="M2"),
            Surface(name="image"),
        ),
        diameter,
        (632.8e-9,),
    )


def singlet(
    r1: float,
    r2: float,
    thickness: float,
    medium: Medium,
    diameter: float,
    back: float = 0.1,
    wavelengths=(587.6e-9,),
) -> OpticalSystem:
    """A lens in air with its stop on the front surface."""
    return OpticalSystem(
        (
            Surface(Shape.from_radius(r1), thickness, medium, stop=True),
            Surface(Shape.from_radius(r2), back),
            Surface(),
        ),
        diameter,
        wavelengths,
    )


WATER_LIKE = ConstantIndex(1.5)


def rays_at_image(system: OpticalSystem, field=(0.0, 0.0)):
    """``(x, y, z)`` on the image surface of a 5 x 5 grid of paraxially aimed pupil rays (NaN for
    the rays that fail, such as those a central obscuration stops)."""
    import numpy as np

    from tiwfs.optics.raytrace.launch import launch

    r = system.entrance_pupil_diameter / 2.0
    x, y = np.meshgrid(np.linspace(-0.7 * r, 0.7 * r, 5), np.linspace(-0.7 * r, 0.7 * r, 5))
    result = launch(system, x, y, field, None)
    return np.where(result.valid, np.array(result.position), np.nan)
