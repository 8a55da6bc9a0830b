"""The header of a ``.zmx`` file: the object, the system aperture, the fields and the
wavelengths (docs/raytrace.md, section 9b).

Header records that carry optics tiwfs does not model are refused, naming the feature;
those with no optics are counted as skipped (:data:`~.zemax_records.HEADER_SKIPPED`).
"""

from __future__ import annotations

import math

from tiwfs.optics.raytrace.paraxial import first_order
from tiwfs.optics.raytrace.surfaces import CircularAperture
from tiwfs.optics.raytrace.system import OpticalSystem
from tiwfs.optics.raytrace.zemax_records import HEADER_SKIPPED, Block, Reader

HEADER_READ = frozenset(
    "MODE NAME UNIT GCAT ENPD FNUM FLOA FTYP XFLN YFLN WAVM WAVL PWAV".split()
    + ["VDXN", "VDYN", "VCXN", "VCYN", "VANN"]
)
"""Header records the reader reads (the vignetting factors: to check they are zero)."""

VIGNETTING = ("VDXN", "VDYN", "VCXN", "VCYN", "VANN")


def check_header(reader: Reader, header: Block) -> None:
    """Refuse header records whose optics are not modelled; count the others as skipped."""
    for line in header.lines:
        if line.keyword in VIGNETTING:
            if any(reader.number(line, i) != 0.0 for i in range(len(line.fields))):
                raise reader.error(
                    line, "vignetting factors are not supported (they reshape the pupil)"
                )
        elif line.keyword not in HEADER_READ:
            reader.skip(line, HEADER_SKIPPED.get(line.keyword, "header record not read"))


def check_object(reader: Reader, block: Block) -> None:
    """Surface 0 must be an object at infinity: the tracer has no finite conjugates."""
    disz = block.get("DISZ")
    if disz is not None and not math.isinf(reader.number(disz, 0, 0)):
        raise reader.error(disz, "only an object at infinity (DISZ INFINITY) is supported", 0)


def pupil_diameter(reader: Reader, header: Block, system: OpticalSystem, scale: float) -> float:
    """Entrance-pupil diameter from ENPD, FNUM (image-space F/#) or FLOA (stop size)."""
    enpd, fnum, floa = header.get("ENPD"), header.get("FNUM"), header.get("FLOA")
    if enpd:
        value = reader.number(enpd, 0) * scale
    elif fnum:
        value = first_order(system).efl / reader.number(fnum, 0)
    elif floa:
        stop = system.surfaces[system.stop_index].aperture
        if not isinstance(stop, CircularAperture):
            raise reader.error(floa, "float by stop size needs a CLAP or FLAP on the stop")
        ratio = stop.semi_diameter / first_order(system).stop_semi_diameter
        value = ratio * system.entrance_pupil_diameter
    else:
        raise reader.error(None, "no system aperture: ENPD, FNUM or FLOA is needed")
    if not value > 0:
        raise reader.error(enpd or fnum or floa, "the entrance pupil diameter must be > 0")
    return abs(value)


def read_wavelengths(reader: Reader, header: Block) -> tuple[float, ...]:
    """WAVM (or the older WAVL) wavelengths in metres, the primary (PWAV) first."""
    table = {}
    for line in header.lines:
        if line.keyword == "WAVM":
            table[int(reader.number(line, 0))] = reader.number(line, 1) * 1e-6
        elif line.keyword == "WAVL":
            table.update({i + 1: float(v) * 1e-6 for i, v in enumerate(line.fields)})
    count = ftyp_count(reader, header, 4) or len(table)
    values = [table[i] for i in sorted(table)[:count]]
    if not values:
        raise reader.error(None, "no wavelength (WAVM or WAVL)")
    pwav = header.get("PWAV")
    primary = int(reader.number(pwav, 0)) if pwav else 1
    if not 1 <= primary <= len(values):
        raise reader.error(pwav, f"primary wavelength {primary} of {len(values)}")
    return (values[primary - 1], *values[: primary - 1], *values[primary:])


def ftyp_count(reader: Reader, header: Block, index: int) -> int:
    """Field ``index`` of FTYP (type, normalisation, fields, wavelengths), 0 when absent."""
    line = header.get("FTYP")
    return int(reader.number(line, index - 1, default=0.0)) if line else 0


def read_fields(reader: Reader, header: Block) -> tuple[tuple[float, float], ...]:
    """XFLN / YFLN angles (FTYP type 0, degrees) as radians."""
    ftyp = header.get("FTYP")
    if ftyp and int(reader.number(ftyp, 0)) != 0:
        raise reader.error(ftyp, "only angle fields (FTYP type 0) are supported")
    columns = []
    for key in ("XFLN", "YFLN"):
        line = header.get(key)
        columns.append([reader.number(line, i) for i in range(len(line.fields))] if line else [])
    count = ftyp_count(reader, header, 3)
    if not count:
        used = [i for c in columns for i, v in enumerate(c) if v != 0.0]
        count = max(used, default=0) + 1
    fields = []
    for i in range(count):
        x, y = (c[i] if i < len(c) else 0.0 for c in columns)
        if max(abs(x), abs(y)) >= 90.0:
            raise reader.error(header.get("YFLN"), f"field {i + 1} is not below 90 degrees")
        fields.append((math.radians(x), math.radians(y)))
    return tuple(fields)
