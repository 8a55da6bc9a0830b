"""First-order (paraxial) data of a system about its unperturbed, possibly folded, axis.

The y-nu trace uses signed indices, ``n' = -n`` at a mirror, with the signed thicknesses of
:mod:`tiwfs.optics.raytrace.system`, so mirrors and lenses obey the same two equations,

    n' u' = n u - y c (n' - n),     y_next = y + t u',

``u`` being the slope ``dy/dz`` along the current axis.  Decenters and tilts are ignored (a
fold only turns the axis), so the data describe the nominal design.

Curvatures, thicknesses and indices may be casadi symbols (a design optimisation,
:mod:`~tiwfs.optics.raytrace.symbolic`): the trace never branches on them, the sign of an index
following the count of mirrors, and the afocal and stop checks apply to numbers only.
"""

from __future__ import annotations

from dataclasses import dataclass

from tiwfs.optics.raytrace.system import OpticalSystem, Surface


@dataclass(frozen=True)
class FirstOrder:
    """Paraxial data for an object at infinity, metres.

    Attributes
    ----------
    efl : float
        Effective focal length ``-y_1 / (n' u')`` (positive for a converging system).
    bfl : float
        Distance from the last surface before the image to the paraxial focus, measured along
        the light's travel (positive when the focus follows that surface).
    image_distance : float
        The same distance as a signed thickness along the axis (negative after an odd number
        of mirrors), i.e. the thickness that puts the image surface at paraxial focus.
    f_number : float
        ``efl / entrance_pupil_diameter``.
    entrance_pupil_position : float
        Axial position of the entrance pupil along ``+z`` from the object-space origin (surface
        0's vertex, unless coordinate breaks precede it and move it).
    entrance_pupil_diameter : float
        As given to the system.
    exit_pupil_position : float
        Distance from the exit pupil to the image surface, along the light's travel
        (positive when the exit pupil precedes the image surface).
    exit_pupil_diameter : float
        Paraxial diameter of the exit pupil.
    stop_semi_diameter : float
        Paraxial marginal-ray height at the stop: the stop radius the EPD implies.
    """

    efl: float
    bfl: float
    image_distance: float
    f_number: float
    entrance_pupil_position: float
    entrance_pupil_diameter: float
    exit_pupil_position: float
    exit_pupil_diameter: float
    stop_semi_diameter: float


def _gaps(system: OpticalSystem) -> list[float]:
    """Axial distance from each traced surface to the next (coordinate breaks included)."""
    gaps: list[float] = []
    for element in system.elements:
        if isinstance(element, Surface):
            gaps.append(element.thickness)
        elif gaps:
            gaps[-1] += element.thickness
    return gaps


def _lead(system: OpticalSystem) -> float:
    """Axial distance from the object-space origin to surface 0 (leading coordinate breaks)."""
    lead = 0.0
    for element in system.elements:
        if isinstance(element, Surface):
            return lead
        lead += element.thickness
    return lead


def _trace(system: OpticalSystem, wavelength: float, y: float, u: float) -> list[tuple]:
    """Paraxial ray from surface 0 with height ``y`` and slope ``u``, up to the image.

    Returns ``(height at surface, signed index after, slope after)`` for each surface before
    the image surface.
    """
    surfaces = system.surfaces
    gaps = _gaps(system)
    n, sign, rows = 1.0, 1.0, []
    for index, surface in enumerate(surfaces[:-1]):
        # The index's sign flips at each mirror: known from the layout, never from a value.
        if surface.mirror:
            n_after, sign = -n, -sign
        else:
            n_after = sign * surface.medium.index(wavelength)
        power = surface.shape.curvature * (n_after - n)
        u = (n * u - y * power) / n_after
        rows.append((y, n_after, u))
        n = n_after
        y = y + gaps[index] * u
    return rows


def marginal_ray(system: OpticalSystem, wavelength: float | None = None) -> list[tuple]:
    """The paraxial marginal ray (entrance-pupil edge, on axis) at each surface before the image.

    ``(height, signed index after, slope after)`` per surface, in metres and radians: what a
    marginal-ray-height thickness solve needs (:mod:`~tiwfs.optics.raytrace.zemax`).
    """
    wavelength = system.resolve_wavelength(wavelength)
    return _trace(system, wavelength, system.entrance_pupil_diameter / 2.0, 0.0)


def first_order(system: OpticalSystem, wavelength: float | None = None) -> FirstOrder:
    """Paraxial data of ``system`` at ``wavelength`` (default the primary one).

    Raises
    ------
    ValueError
        For an afocal system (no finite focus) or a stop the marginal ray does not reach.
    """
    wavelength = system.resolve_wavelength(wavelength)
    gaps = _gaps(system)
    stop = system.stop_index
    half = system.entrance_pupil_diameter / 2.0
    marginal = _trace(system, wavelength, half, 0.0)
    unit_height = _trace(system, wavelength, 1.0, 0.0)
    unit_slope = _trace(system, wavelength, 0.0, 1.0)
    y_last, n_last, u_last = marginal[-1]
    if _is_number(u_last) and u_last == 0:
        raise ValueError("the system is afocal: the paraxial marginal ray leaves parallel")
    efl = -half / (n_last * u_last)
    image_distance = -y_last / u_last
    travel = -1.0 if sum(s.mirror for s in system.surfaces[:-1]) % 2 else 1.0

    def height(rows, index):
        return rows[index][0] if index < len(rows) else _image_height(rows, gaps)

    stop_height_a, stop_height_b = height(unit_height, stop), height(unit_slope, stop)
    if _is_number(stop_height_a) and stop_height_a == 0:
        raise ValueError("the paraxial marginal ray crosses the axis at the stop")
    entrance = stop_height_b / stop_height_a  # from surface 0's vertex
    # Chief ray: slope 1 in object space, through the stop centre.
    start = -entrance
    chief_y = start * unit_height[-1][0] + unit_slope[-1][0]
    chief_u = start * unit_height[-1][2] + unit_slope[-1][2]
    if _is_number(chief_u) and chief_u == 0:
        exit_position, exit_diameter = float("inf"), float("inf")
    else:
        z_exit = -chief_y / chief_u
        exit_position = (gaps[-2] - z_exit) * travel
        exit_diameter = 2.0 * abs(y_last + u_last * z_exit)
    return FirstOrder(
        efl=efl,
        bfl=image_distance * travel,
        image_distance=image_distance,
        f_number=efl / system.entrance_pupil_diameter,
        entrance_pupil_position=entrance + _lead(system),
        entrance_pupil_diameter=system.entrance_pupil_diameter,
        exit_pupil_position=exit_position,
        exit_pupil_diameter=exit_diameter,
        stop_semi_diameter=abs(half * stop_height_a),
    )


def paraxial_data(system: OpticalSystem, wavelength: float | None = None) -> FirstOrder:
    """:func:`first_order` of a numeric system, computed once per system and wavelength:
    every launch of rays needs the entrance pupil.

    The cache lives on the (frozen) system itself, so it goes with it.
    """
    wavelength = system.resolve_wavelength(wavelength)
    cache = system.__dict__.setdefault("_paraxial", {})
    if wavelength not in cache:
        cache[wavelength] = first_order(system, wavelength)
    return cache[wavelength]


def _is_number(value) -> bool:
    """True for a plain number (a casadi expression is never compared with a value)."""
    return isinstance(value, int | float)


def _image_height(rows: list[tuple], gaps: list[float]) -> float:
    """Ray height on the image surface (the stop may be the image surface itself)."""
    y, _, u = rows[-1]
    return y + gaps[-2] * u
