"""Cross-check of the Zemax ``.zmx`` reader and writer against Optiland's own reader (a script).

Run from the repository root (Optiland is optional and not a dependency of tiwfs)::

    .venv/bin/python benchmarks/validate_zemax.py

Two sets of systems, each compared at the primary wavelength on axis:

1. **read**: every ``.zmx`` in ``tests/optics/raytrace/zmx/`` is loaded by tiwfs
   (``load_zmx``, with ``TEST.AGF``) and by Optiland (``optiland.fileio.load_zemax_file``);
2. **written**: Hubble and the singlet (``optics/raytrace/examples/``), the Cooke triplet
   (loaded from its ``.zmx`` by tiwfs) and both arms of
   ``configurations/examples/fizeau_0p5m.toml`` (what ``tiwfs layout --export-prescriptions``
   writes) are written by ``write_zmx`` and that file is loaded by Optiland.

Figures compared:

- **EFL.** tiwfs's ``first_order(system).efl`` against Optiland's ``paraxial.f2()``.
  Optiland's ``f2 = -y / u'`` leaves out the image-space index, so after an odd number of
  mirrors its sign is the opposite of the Zemax convention (EFL > 0 for a converging
  system, ``-y / (n' u')``) that tiwfs follows; the magnitudes are compared and the sign
  difference is printed as ``sign``.
- **Zernike terms.** Noll terms 1-37 (unit RMS; Optiland's ``zernike_type="noll"`` has the
  same ordering and normalisation, checked in its ``NollZernike._norm_constant`` and
  ``_index_to_number``), in waves.  tiwfs fits a 128 x 128 ``pupil_map``, Optiland its
  ``ZernikeOPD`` on 24 hexapolar rings; both are referenced to the chief ray, and
  Optiland's OPD has the opposite sign (``OPL(chief) - OPL(ray)``; tiwfs ``OPL(ray) -
  OPL(chief)``, docs/raytrace.md), so its coefficients are negated.  Both sides run
  without clear apertures: Optiland ignores ``OBSC`` (Hubble's central obscuration), and a
  fit over an annulus is not the fit over the disk.

Where Optiland's reader differs from OpticStudio, the script makes up for it and says so:
it keeps the stored ``DISZ`` of a ``MAZH`` solve (Optiland's own marginal-ray-height solve, a
paraxial one, is applied; on a folded path, which that solve refuses, and for a real-ray solve,
pupil zone not 0, tiwfs's solved thickness is written into a copy; a solve on the image
surface's thickness is left out, as tiwfs leaves it out, and a nonzero stored thickness of
the image surface, across which Optiland would evaluate its wavefront, is set to 0), and it
reads ``FLOA``'s stop ``DIAM``, a semi-diameter, as a diameter (doubled).
Optiland's reader leaves ray aiming off: for a file that asks for it (``RAIM``), its iterative
aimer is turned on, the stop sized as tiwfs sizes it (``"real"``: its own real-ray strategy;
``"paraxial"``: its paraxial-reference strategy, put in place of the one it would choose for
the comparison only; with ``FLOA`` that is the stop's own size, which tiwfs aims at).
Where Optiland has no first-order model (the Fizeau reference arm), real rays through six
pupil points are compared at the image instead (limit 1e-9 m).

Pass rule: ``|EFL_tiwfs - |EFL_Optiland|| <= 1e-5 |EFL|``, and for every Noll term
``|Z_tiwfs - Z_Optiland| <= 3 %`` of the largest ``|Z_j|`` with ``j >= 2`` (piston depends
on the pupil sampling, and a per-term rule would judge terms that are numerical noise).
Exit status 1 if any system fails, 2 if Optiland is not importable.
"""

from __future__ import annotations

import contextlib
import importlib.util
import math
import re
import sys
import tempfile
import warnings
from dataclasses import dataclass
from importlib.resources import files
from pathlib import Path

import numpy as np

from tiwfs.analysis.bench.arguments import script_parser
from tiwfs.optics.raytrace.files.agf import read_zemax_text
from tiwfs.optics.raytrace.files.prescription import load_prescription
from tiwfs.optics.raytrace.files.zemax import load_zmx
from tiwfs.optics.raytrace.files.zemax_export import write_zmx
from tiwfs.optics.raytrace.launch import launch
from tiwfs.optics.raytrace.paraxial import first_order
from tiwfs.optics.raytrace.system import OpticalSystem
from tiwfs.optics.raytrace.wavefront import pupil_map

ROOT = Path(__file__).resolve().parent.parent
ZMX = ROOT / "tests" / "optics" / "raytrace" / "zmx"
AGF = ZMX / "TEST.AGF"
EXAMPLES = files("tiwfs.optics.raytrace") / "examples"
FIZEAU = ROOT / "configurations" / "examples" / "fizeau_0p5m.toml"
TERMS = 37  # Noll 1..37: spherical aberration up to the 8th order (j = 4, 11, 22, 37)
GRID = 128  # tiwfs pupil-map size
RINGS = 24  # Optiland hexapolar rings

# The Hubble cross-check's script, for its helpers (loaded by path: the optional test imports
# this file without benchmarks/ on sys.path).
_spec = importlib.util.spec_from_file_location(
    "validate_optiland", Path(__file__).with_name("validate_optiland.py")
)
_optiland = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(_optiland)

EFL_LIMIT = 1e-5  # relative
ZERNIKE_LIMIT = 0.03  # of the largest |Z_j|, j >= 2
RAY_LIMIT = 1e-9  # m, image positions where Optiland has no first-order model
PUPIL_POINTS = ((0.0, 0.0), (1.0, 0.0), (-1.0, 0.0), (0.0, 1.0), (0.0, -1.0), (0.5, -0.3))


@dataclass(frozen=True)
class Comparison:
    """One system's figures on both sides (EFL in metres, Zernike terms in waves)."""

    name: str
    efl: float
    optiland_efl: float
    zernike: np.ndarray
    optiland_zernike: np.ndarray
    note: str = ""
    ray_difference: float = math.nan

    @property
    def efl_difference(self) -> float:
        """Relative difference of the EFL magnitudes (Optiland's sign convention aside)."""
        return abs(abs(self.efl) - abs(self.optiland_efl)) / abs(self.efl)

    @property
    def largest_term(self) -> float:
        """The largest ``|Z_j|``, ``j >= 2``, of both sides (the Zernike scale), waves."""
        return float(max(np.abs(self.zernike[1:]).max(), np.abs(self.optiland_zernike[1:]).max()))

    @property
    def zernike_difference(self) -> float:
        """Largest ``|Z_tiwfs - Z_Optiland|`` over j = 1..37, as a fraction of the scale."""
        return float(np.abs(self.zernike - self.optiland_zernike).max() / self.largest_term)

    @property
    def passed(self) -> bool:
        """Every figure Optiland could give (NaN where it could not) within the limits."""
        return not (
            self.efl_difference > EFL_LIMIT
            or self.zernike_difference > ZERNIKE_LIMIT
            or self.ray_difference > RAY_LIMIT
        )


def tiwfs_zernike(system: OpticalSystem) -> np.ndarray:
    """Noll terms 1..TERMS of the on-axis OPD, waves, without apertures."""
    wavefront = pupil_map(_optiland.without_apertures(system), GRID)
    terms = wavefront.zernike(TERMS)
    return np.array([terms[j] for j in range(1, TERMS + 1)]) / wavefront.wavelength


def optiland_zernike(lens) -> np.ndarray:
    """Noll terms 1..TERMS of Optiland's on-axis OPD in tiwfs's sign, waves, no apertures."""
    from optiland.wavefront import ZernikeOPD

    for surface in lens.surfaces:
        surface.aperture = None
    fit = ZernikeOPD(
        lens, (0.0, 0.0), "primary", num_rings=RINGS, zernike_type="noll", num_terms=TERMS
    )
    return -np.asarray(fit.coeffs, dtype=float)


def solves(path: Path) -> list[tuple[int, float, float]]:
    """The file's ``MAZH h zone`` solves: ``(surface number, h, zone)``, h in the lens unit."""
    found = []
    for block in re.split(r"^SURF ", read_zemax_text(path), flags=re.MULTILINE)[1:]:
        match = re.search(r"^\s*MAZH\s+(\S+)(?:\s+(\S+))?", block, flags=re.MULTILINE)
        if match:
            zone = float(match.group(2)) if match.group(2) else 0.0
            found.append((int(block.split()[0]), float(match.group(1)), zone))
    return found


def coordinate_breaks(path: Path) -> set[int]:
    """Surface numbers of the file's ``TYPE COORDBRK`` blocks (Optiland folds them away)."""
    blocks = re.split(r"^SURF ", read_zemax_text(path), flags=re.MULTILINE)[1:]
    return {int(b.split()[0]) for b in blocks if re.search(r"TYPE\s+COORDBRK", b)}


def with_thickness(path: Path, thicknesses: dict[int, float], folder: Path) -> Path:
    """A copy of ``path`` whose surfaces ``n`` have ``DISZ thicknesses[n]`` (mm; UTF-8)."""
    blocks = re.split(r"^(?=SURF )", read_zemax_text(path), flags=re.MULTILINE)
    for index, block in enumerate(blocks):
        number = int(block.split()[1]) if block.startswith("SURF ") else -1
        if number in thicknesses:
            disz = f"DISZ {thicknesses[number]!r}"
            blocks[index] = re.sub(r"DISZ\s+\S+", disz, block, count=1)
    copy = folder / f"solved_{path.name}"
    copy.write_text("".join(blocks), encoding="utf-8")
    return copy


def optiland_lens(path: Path, system: OpticalSystem, folder: Path):
    """Optiland's reading of ``path``, with the file's ``MAZH`` solves applied, and a note.

    Optiland's reader keeps the stored ``DISZ`` of a solved thickness, where OpticStudio (and
    tiwfs) recompute the solve: Optiland's own marginal-ray-height solve, a paraxial one, is
    applied instead.  Where it cannot stand in, the thickness tiwfs solved is written into a
    copy of the file: a folded path (which Optiland's solve refuses) and a real-ray solve
    (pupil zone not 0).  A solve on the image surface's thickness is left out, as tiwfs
    leaves it out (nothing follows it).
    """
    from optiland.fileio import load_zemax_file
    from optiland.paraxial_path import UnsupportedParaxialGeometryError

    breaks, notes = coordinate_breaks(path), []
    last = len(system.elements)  # the image surface's number in the file
    found = [(n, h, zone) for n, h, zone in solves(path) if n < last]
    if len(found) < len(solves(path)):
        notes.append("MAZH on the image surface: left out, as tiwfs leaves it out")

    def ours(number):
        return system.elements[number - 1].thickness * 1e3  # tiwfs: file surface n - 1

    def load(thicknesses):
        lens = load_zemax_file(str(with_thickness(path, thicknesses, folder)))
        if lens.aperture.ap_type == "float_by_stop_size":
            # Optiland takes the stop's DIAM, a semi-diameter in Zemax, for the stop diameter.
            lens.set_aperture(aperture_type="float_by_stop_size", value=2 * lens.aperture.value)
        return lens

    written = {n: ours(n) for n, _, zone in found if zone}
    for number in written:
        notes.append(f"MAZH on surface {number}: tiwfs's {written[number]:.6f} mm (real ray)")
    image = re.split(r"^SURF ", read_zemax_text(path), flags=re.MULTILINE)[-1]
    stored = re.search(r"^\s*DISZ\s+(\S+)", image, flags=re.MULTILINE)
    if stored and stored.group(1) != "INFINITY" and float(stored.group(1)) != 0:
        # Optiland's wavefront is evaluated that far beyond the image surface; nothing
        # follows the image surface in OpticStudio or tiwfs, so its thickness means nothing.
        written[last] = 0.0
        notes.append(f"the image surface's DISZ {stored.group(1)} set to 0 for Optiland")
    lens = load(written)
    for number, height, zone in found:
        if zone:
            continue
        target = number + 1 - sum(b <= number for b in breaks)  # Optiland's surface index
        try:
            lens.solves.add("marginal_ray_height", target, height=height)
        except UnsupportedParaxialGeometryError:
            written[number] = ours(number)
            lens = load(written)  # the solves applied so far are in ``written`` or redone
            for n, h, z in found:
                if n < number and not z and n not in written:
                    lens.solves.add(
                        "marginal_ray_height", n + 1 - sum(b <= n for b in breaks), height=h
                    )
            notes.append(
                f"MAZH on surface {number}: tiwfs's {written[number]:.6f} mm (Optiland: folded)"
            )
            continue
        image = np.ravel(lens.surfaces[target].geometry.cs.z)[0]
        gap = image - np.ravel(lens.surfaces[target - 1].geometry.cs.z)[0]
        notes.append(f"MAZH on surface {number}: {ours(number):.9f} mm, Optiland {gap:.9f} mm")
    if lens.aperture.ap_type == "float_by_stop_size":
        notes.insert(0, "FLOA: Optiland's stop size doubled (it reads DIAM as a diameter)")
    return lens, "; ".join(notes)


def ray_difference(system: OpticalSystem, lens) -> float:
    """Largest image-position difference of rays through PUPIL_POINTS, on axis, metres.

    Optiland gives global coordinates, tiwfs the image surface's own: they are compared only
    when Optiland's image points share one global z (an image plane normal to z), else NaN.
    """
    px, py = (np.array(v) for v in zip(*PUPIL_POINTS, strict=True))
    half = system.entrance_pupil_diameter / 2
    ours = launch(_optiland.without_apertures(system), px * half, py * half)
    theirs = lens.trace_generic(0.0, 0.0, px, py, system.wavelengths[0] * 1e6)
    z = np.ravel(theirs.z)
    if np.ptp(z) > 1e-9:
        return math.nan
    dx = ours.position[0] - np.ravel(theirs.x) / 1e3
    dy = ours.position[1] - np.ravel(theirs.y) / 1e3
    return float(np.abs(np.concatenate([dx, dy])).max())


@contextlib.contextmanager
def aimed_like(lens, system: OpticalSystem):
    """Optiland's ``lens`` with its iterative ray aimer on, its stop sized as tiwfs's
    ``system.ray_aiming`` says, while the block runs (nothing changes without aiming)."""
    if not system.ray_aiming:
        yield lens
        return
    import optiland.rays.ray_aiming.initialization as initialization

    chosen = initialization.get_stop_radius_strategy
    lens.ray_tracer.set_aiming("iterative", max_iter=50, tol=1e-12)
    if system.ray_aiming in (True, "paraxial"):  # with FLOA too: the stop's own size

        def paraxial(optic, mode):
            return initialization.ParaxialReferenceStrategy(optic)

        initialization.get_stop_radius_strategy = paraxial
    try:
        yield lens
    finally:
        initialization.get_stop_radius_strategy = chosen


def compare(name: str, system: OpticalSystem, zmx: Path, folder: Path) -> Comparison:
    """tiwfs's ``system`` against Optiland's reading of the file ``zmx``."""
    from optiland.paraxial_path import UnsupportedParaxialGeometryError

    lens, note = optiland_lens(zmx, system, folder)
    if system.ray_aiming:
        note = "; ".join(filter(None, [note, f"Optiland aims rays ({system.ray_aiming} stop)"]))
    try:
        efl = float(lens.paraxial.f2()) / 1e3
    except UnsupportedParaxialGeometryError:
        # No EFL, and no chief-ray reference sphere for its OPD: real rays are compared.
        with aimed_like(lens, system):
            rays = ray_difference(system, lens)
        note = f"Optiland has no first-order model of this geometry; image rays differ {rays:.1e} m"
        nan = np.full(TERMS, np.nan)
        return Comparison(
            name, first_order(system).efl, math.nan, tiwfs_zernike(system), nan, note, rays
        )
    with aimed_like(lens, system):
        theirs = optiland_zernike(lens)
    return Comparison(name, first_order(system).efl, efl, tiwfs_zernike(system), theirs, note)


def exported_systems() -> dict[str, OpticalSystem]:
    """The systems tiwfs writes: examples, the triplet and the Fizeau layout's two arms."""
    # Imported here: the optics-level test imports this script and uses the rest only.
    from tiwfs.configurations.design_file import load_design

    arms = load_design(FIZEAU).arms
    return {
        "hubble.toml": load_prescription(EXAMPLES / "hubble.toml"),
        "singlet.toml": load_prescription(EXAMPLES / "singlet.toml"),
        "cooke_triplet.zmx": load_zmx(ZMX / "cooke_triplet.zmx", [AGF]),
        "fizeau_0p5m main arm": arms.main,
        "fizeau_0p5m reference arm": arms.reference,
    }


def read_comparisons(folder: Path) -> list[Comparison]:
    """Every shipped ``.zmx`` read by both programs (``folder`` for solved copies)."""
    return [
        compare(path.name, load_zmx(path, [AGF]), path, folder)
        for path in sorted(ZMX.glob("*.zmx"))
    ]


def written_comparisons(folder: Path) -> list[Comparison]:
    """Every exported system written by ``write_zmx`` into ``folder`` and read back by Optiland."""
    result = []
    for index, (name, system) in enumerate(exported_systems().items()):
        written = write_zmx(system, folder / f"export{index}.zmx")
        result.append(compare(name, system, written, folder))
    return result


def print_table(title: str, rows: list[Comparison]) -> None:
    """One line per system, and the Zernike terms above 1 % of the scale."""
    print(f"\n{title}")
    print(
        f"   {'system':<27} {'EFL tiwfs [m]':>17} {'rel. diff':>9} {'sign':>4} "
        f"{'max|Z| [w]':>11} {'max dZ':>8} {'result':>6}"
    )
    for row in rows:
        sign = "same" if np.sign(row.optiland_efl) == np.sign(row.efl) else "opp."
        sign = "n/a" if math.isnan(row.optiland_efl) else sign
        theirs = [f"{v:+.5f}" if not math.isnan(v) else "n/a" for v in row.optiland_zernike]
        print(
            f"   {row.name:<27} {row.efl:17.12f} {row.efl_difference:9.1e} {sign:>4} "
            f"{row.largest_term:11.4e} {row.zernike_difference:8.1e} "
            f"{'pass' if row.passed else 'FAIL':>6}"
        )
        shown = np.flatnonzero(np.abs(row.zernike) > 0.01 * row.largest_term) + 1
        terms = ", ".join(f"Z{j} {row.zernike[j - 1]:+.5f}/{theirs[j - 1]}" for j in shown)
        print(f"   {'':<27} tiwfs/Optiland [waves]: {terms}")
        if row.note:
            print(f"   {'':<27} {row.note}")


def main() -> int:
    if _optiland.optiland_missing("validate_zemax"):
        return 2
    warnings.simplefilter("ignore")  # Optiland's numba kernels print compiler diagnostics
    print(
        f"On axis, primary wavelength; Noll Z1-Z{TERMS}; pass: EFL to {EFL_LIMIT:g} relative, "
        f"every term to {ZERNIKE_LIMIT:.0%} of the largest |Zj|, j >= 2"
    )
    with tempfile.TemporaryDirectory() as folder:
        read = read_comparisons(Path(folder))
        written = written_comparisons(Path(folder))
    print_table("1. Files in tests/optics/raytrace/zmx read by tiwfs and by Optiland", read)
    print_table("2. Systems written by write_zmx, read by Optiland", written)
    failed = [row.name for row in read + written if not row.passed]
    if failed:
        print("\nDISAGREEMENT beyond the limits: " + ", ".join(failed))
        return 1
    print(f"\nAll {len(read) + len(written)} systems agree within the limits.")
    return 0


if __name__ == "__main__":
    script_parser(__doc__).parse_args()  # no arguments; --help: the docstring
    sys.exit(main())
