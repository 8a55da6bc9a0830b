"""Cross-check of the ray engine against Optiland on the shipped Hubble prescription (a script).

Run from the repository root (Optiland is optional and not a dependency of tiwfs)::

    .venv/bin/python benchmarks/validate_optiland.py

The prescription ``optics/raytrace/examples/hubble.toml`` is loaded by tiwfs and rebuilt in
Optiland (which works in millimetres; the same construction as
``analysis/bench/raytrace.py``'s ``optiland_tracer``), with the fields 0 and 0.1 deg.  The
script prints

1. first-order data: EFL, back focal distance (Optiland: from a copy whose image sits 6 m
   after M2, so that its ``F2`` is a real solve, not the tiwfs solve read back), F-number,
   exit-pupil distance and diameter;
2. image-surface ray positions at a few normalised entrance-pupil points, both fields;
3. the OPD in waves at matching pupil points: Optiland's ``Wavefront`` (chief-ray reference
   sphere, hexapolar rings) gives the normalised entrance-pupil points it traced
   (``Wavefront.distribution.x / .y``; its ``pupil_x / pupil_y`` are exit-pupil millimetres,
   ``P * XPD / 2`` up to pupil distortion), and tiwfs traces the same points times ``D / 2``.
   tiwfs's OPD is ``OPL(ray) - OPL(chief)``, Optiland's the opposite, so the table shows
   tiwfs against ``-Optiland``;
4. why the maximum of a tiwfs pupil map at 0.1 deg (2.9984 waves) is below the maximum over
   Optiland's rings (3.0003 waves): the ``-y`` rim pixel of the grid is vignetted by the
   1.2 m clear aperture of M1 (the rim lies 65 mm before the entrance-pupil plane the rays
   are aimed at), and Optiland's copy has no clear apertures.

Both traces run without clear apertures (Optiland's copy has none; tiwfs's apertures are
removed) so that every point is compared; the count of points the shipped apertures
vignette is printed.  Exit status 1 if any agreement limit below is exceeded, 2 if Optiland
is not importable.
"""

from __future__ import annotations

import math
import sys
import warnings
from importlib.resources import files

import numpy as np

from tiwfs.analysis.bench.arguments import script_parser
from tiwfs.optics.raytrace.files.prescription import load_prescription
from tiwfs.optics.raytrace.launch import launch
from tiwfs.optics.raytrace.paraxial import first_order
from tiwfs.optics.raytrace.system import OpticalSystem
from tiwfs.optics.raytrace.wavefront import opd, pupil_map, reference_sphere

HUBBLE = files("tiwfs.optics.raytrace") / "examples" / "hubble.toml"
FIELDS_DEG = (0.0, 0.1)
PUPIL_POINTS = ((0.0, 0.0), (0.0, 1.0), (0.0, -1.0), (1.0, 0.0), (0.5, 0.5), (-0.7, 0.3))
RINGS = 12  # Optiland hexapolar rings: 1 + 6 * (1 + ... + 12) = 469 points
MM = 1e3

# Agreement limits (exit status 1 beyond them).
POSITION_LIMIT = 1e-12  # m
OPD_LIMIT = 1e-6  # waves
PARAXIAL_LIMIT = 1e-9  # relative


def optiland_lens(system: OpticalSystem, fields_deg, image_thickness: float | None = None):
    """The Hubble prescription rebuilt in Optiland (mm, um), no clear apertures."""
    from optiland.optic import Optic

    lens = Optic()
    lens.add_surface(index=0, radius=np.inf, thickness=np.inf)
    last = len(system.surfaces) - 2
    for index, surface in enumerate(system.surfaces[:-1], start=1):
        thickness = surface.thickness
        if image_thickness is not None and index - 1 == last:
            thickness = image_thickness
        lens.add_surface(
            index=index,
            radius=surface.shape.radius * MM,
            conic=surface.shape.conic,
            thickness=thickness * MM,
            material="mirror",
            is_stop=surface.stop,
        )
    lens.add_surface(index=len(system.surfaces))
    lens.set_aperture(aperture_type="EPD", value=system.entrance_pupil_diameter * MM)
    lens.set_field_type(field_type="angle")
    for angle in fields_deg:
        lens.add_field(y=angle)
    lens.add_wavelength(value=system.wavelengths[0] * 1e6, is_primary=True)
    return lens


def without_apertures(system: OpticalSystem) -> OpticalSystem:
    """The same system with every clear aperture removed."""
    for index, surface in enumerate(system.surfaces):
        if surface.aperture is not None:
            system = system.replace_surface(index, aperture=None)
    return system


def paraxial_rows(system: OpticalSystem, fields_deg) -> list[tuple[str, float, float]]:
    """``(name, tiwfs, optiland)`` first-order data in metres (F-number dimensionless)."""
    data = first_order(system)
    lens = optiland_lens(system, fields_deg)
    # A copy with the image 6 m after M2: its back focal point F2 is found by Optiland itself.
    moved = optiland_lens(system, fields_deg, image_thickness=6.0)
    bfl = (6.0 * MM + float(moved.paraxial.F2())) / MM
    return [
        ("EFL", data.efl, float(lens.paraxial.f2()) / MM),
        ("back focal distance", data.bfl, bfl),
        ("F-number", data.f_number, float(lens.paraxial.FNO())),
        # tiwfs: exit pupil to image along the light; Optiland: XPL from the image surface.
        ("exit pupil before image", data.exit_pupil_position, -float(lens.paraxial.XPL()) / MM),
        ("exit pupil diameter", data.exit_pupil_diameter, float(lens.paraxial.XPD()) / MM),
        ("entrance pupil z", data.entrance_pupil_position, float(lens.paraxial.EPL()) / MM),
    ]


def optiland_missing(script: str) -> bool:
    """True, with a message on stderr naming ``script``, when Optiland is not importable."""
    try:
        import optiland  # noqa: F401
    except ImportError:
        print(
            f"{script}: Optiland is not importable (it is not a tiwfs dependency); "
            "install it with `pip install optiland` to run this comparison.",
            file=sys.stderr,
        )
        return True
    return False


def main() -> int:
    if optiland_missing("validate_optiland"):
        return 2
    from optiland.wavefront import Wavefront

    warnings.simplefilter("ignore")  # Optiland's numba kernels print compiler diagnostics
    system = load_prescription(HUBBLE)
    free = without_apertures(system)
    wavelength = system.wavelengths[0]
    half = system.entrance_pupil_diameter / 2
    lens = optiland_lens(system, FIELDS_DEG)
    failures = []

    print(
        f"Hubble prescription ({HUBBLE.name}), {wavelength * 1e9:.1f} nm, fields {FIELDS_DEG} deg"
    )
    print("\n1. First-order data [m]")
    print(f"   {'quantity':<24} {'tiwfs':>18} {'Optiland':>18} {'rel. diff':>10}")
    for name, ours, theirs in paraxial_rows(system, FIELDS_DEG):
        scale = max(abs(ours), abs(theirs), 1e-300)
        rel = abs(ours - theirs) / scale if scale > 1e-12 else abs(ours - theirs)
        print(f"   {name:<24} {ours:18.10f} {theirs:18.10f} {rel:10.1e}")
        if rel > PARAXIAL_LIMIT:
            failures.append(f"first-order {name}")

    print("\n2. Image-surface ray positions (normalised entrance-pupil point P, field H)")
    print(
        f"   {'field':>5} {'Px':>5} {'Py':>5} {'tiwfs x [m]':>15} {'tiwfs y [m]':>15} "
        f"{'dx [m]':>9} {'dy [m]':>9}"
    )
    worst_position = 0.0
    for angle in FIELDS_DEG:
        h = angle / max(FIELDS_DEG)
        px, py = (np.array(v) for v in zip(*PUPIL_POINTS, strict=True))
        ours = launch(free, px * half, py * half, (0.0, math.radians(angle)))
        theirs = lens.trace_generic(0.0, h, px, py, wavelength * 1e6)
        tx, ty = np.asarray(theirs.x) / MM, np.asarray(theirs.y) / MM
        for i in range(len(px)):
            dx, dy = ours.position[0][i] - tx[i], ours.position[1][i] - ty[i]
            worst_position = max(worst_position, abs(dx), abs(dy))
            print(
                f"   {angle:5.2f} {px[i]:5.2f} {py[i]:5.2f} {ours.position[0][i]:15.9f} "
                f"{ours.position[1][i]:15.9f} {dx:9.1e} {dy:9.1e}"
            )
    print(f"   largest position difference: {worst_position:.1e} m")
    if worst_position > POSITION_LIMIT:
        failures.append("image positions")

    print(f"\n3. OPD [waves] at Optiland's hexapolar points ({RINGS} rings), tiwfs vs -Optiland")
    wave = Wavefront(
        lens, fields="all", wavelengths="primary", num_rays=RINGS, distribution="hexapolar"
    )
    px, py = np.asarray(wave.distribution.x), np.asarray(wave.distribution.y)
    shown = [0, 1, len(px) // 3, len(px) // 2, len(px) - 1]
    worst_opd = 0.0
    for angle in FIELDS_DEG:
        h = angle / max(FIELDS_DEG)
        data = wave.get_data((0.0, h), wavelength * 1e6)
        field = (0.0, math.radians(angle))
        ours, valid = opd(free, px * half, py * half, field)
        ours = ours / wavelength
        theirs = -np.asarray(data.opd)
        if not valid.all():
            failures.append(f"tiwfs rays failed at {angle} deg")
        difference = np.abs(ours - theirs)
        worst_opd = max(worst_opd, float(difference.max()))
        sphere = reference_sphere(free, field)
        vignetted = int((~launch(system, px * half, py * half, field).valid).sum())
        print(
            f"   field {angle} deg: reference-sphere radius tiwfs {sphere.radius:.9f} m, "
            f"Optiland {float(data.radius) / MM:.9f} m"
        )
        print(
            f"   {'Px':>8} {'Py':>8} {'exit x mm':>10} {'exit y mm':>10} {'tiwfs':>12} "
            f"{'-Optiland':>12} {'diff':>9}"
        )
        for i in shown:
            print(
                f"   {px[i]:8.4f} {py[i]:8.4f} {float(data.pupil_x[i]):10.3f} "
                f"{float(data.pupil_y[i]):10.3f} {ours[i]:12.7f} {theirs[i]:12.7f} "
                f"{ours[i] - theirs[i]:9.1e}"
            )
        print(
            f"   over {len(px)} points: max |OPD| tiwfs {np.abs(ours).max():.7f}, "
            f"Optiland {np.abs(theirs).max():.7f}; max |diff| {difference.max():.1e} waves; "
            f"{vignetted} of them vignetted by the shipped clear apertures"
        )
    if worst_opd > OPD_LIMIT:
        failures.append("OPD")

    print("\n4. tiwfs pupil map (64 x 64, Fourier grid) at 0.1 deg against the ring maximum")
    field = (0.0, math.radians(max(FIELDS_DEG)))
    grid = pupil_map(system, 64, field)
    edge = grid.y[1, 0]  # row 1 of the grid sits at y = -D/2 exactly
    print(
        f"   max |OPD| on the grid {np.abs(grid.opd[grid.mask]).max() / wavelength:.7f} waves; "
        f"pixel (x 0, y {edge:+.3f} m) in mask: {bool(grid.mask[1, 32])}"
    )
    rim, _ = opd(free, np.array([0.0]), np.array([edge]), field)
    print(
        f"   that pixel traced without apertures: {rim[0] / wavelength:.7f} waves "
        f"(with them: vignetted = {not bool(launch(system, 0.0, edge, field).valid)})"
    )

    if failures:
        print("\nDISAGREEMENT beyond the limits: " + ", ".join(failures))
        return 1
    print(
        f"\nAgreement: first-order data to {PARAXIAL_LIMIT:g} relative, positions to "
        f"{POSITION_LIMIT:g} m, OPD to {OPD_LIMIT:g} waves."
    )
    return 0


if __name__ == "__main__":
    script_parser(__doc__).parse_args()  # no arguments; --help: the docstring
    sys.exit(main())
