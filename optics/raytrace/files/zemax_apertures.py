"""The clear aperture and obscuration of a ``.zmx`` surface (docs/raytrace.md, section 9b).

Clear apertures: ``CLAP min max`` (a circle, an annulus when ``min > 0``), ``FLAP 0 r``
(floating: a circle of the semi-diameter), ``SQAP hx hy`` (a rectangle), ``ELAP hx hy`` (an
ellipse).  Obscurations: ``OBSC min max`` (the disk or ring between the radii is opaque),
``SQOB hx hy`` and ``ELOB hx hy`` (an opaque rectangle or ellipse).  ``OBDC x y`` decentres
them.  ``DIAM`` clips nothing, as in OpticStudio, where a semi-diameter is not an aperture.
A surface holds one clear aperture or one obscuration, except a central ``OBSC 0 r`` inside
a circular ``CLAP 0 R`` or ``FLAP`` (an annulus); other combinations are refused.
"""

from __future__ import annotations

import math

from tiwfs.optics.io.toml_input import InputError
from tiwfs.optics.raytrace.files.zemax_records import Block, Reader
from tiwfs.optics.raytrace.surfaces import (
    Aperture,
    CircularAperture,
    EllipticalAperture,
    Obscuration,
    RectangularAperture,
)

CLEAR = ("CLAP", "FLAP", "SQAP", "ELAP")
OPAQUE = ("OBSC", "SQOB", "ELOB")


def read_aperture(reader: Reader, block: Block, scale: float) -> Aperture | None:
    """The surface's aperture (metres), or ``None`` when it clips nothing."""
    k = block.number
    clear = [block.get(key) for key in CLEAR if block.get(key) is not None]
    opaque = [block.get(key) for key in OPAQUE if block.get(key) is not None]
    if not clear and not opaque:
        return None
    for lines, keys in ((clear, CLEAR), (opaque, OPAQUE)):
        if len(lines) > 1:
            listed = f"{', '.join(keys[:-1])} or {keys[-1]}"
            raise reader.error(lines[1], f"a surface has one aperture: {listed}", k)
    decenter = block.get("OBDC")
    center = (
        (reader.number(decenter, 0, k) * scale, reader.number(decenter, 1, k) * scale)
        if decenter
        else (0.0, 0.0)
    )

    def numbers(line, *indices):
        return (reader.number(line, i, k) * scale for i in indices)

    line = (clear or opaque or [None])[0]
    try:
        if opaque and not _central_in_circle(reader, clear, opaque[0], k):
            if clear:
                raise reader.error(
                    opaque[0],
                    f"an obscuration other than a central OBSC 0 r with a {clear[0].keyword} "
                    "on one surface is not supported",
                    k,
                )
            line = opaque[0]
            if line.keyword == "OBSC":
                inner, outer = numbers(line, 0, 1)
                return Obscuration(CircularAperture(outer, inner, center))
            shape = RectangularAperture if line.keyword == "SQOB" else EllipticalAperture
            return Obscuration(shape(*numbers(line, 0, 1), center))
        if not clear:
            (inner,) = numbers(opaque[0], 1)  # a central obscuration with no outer edge
            return CircularAperture(math.inf, inner, center)
        kind = line.keyword
        if kind in ("SQAP", "ELAP"):
            shape = RectangularAperture if kind == "SQAP" else EllipticalAperture
            return shape(*numbers(line, 0, 1), center)
        inner, outer = numbers(line, 0, 1) if kind == "CLAP" else (0.0, *numbers(line, 1))
        if opaque:
            (inner,) = numbers(opaque[0], 1)
        return CircularAperture(outer, inner, center)
    except InputError:
        raise  # already names the file, the line and the surface
    except ValueError as error:
        raise reader.error(line, str(error), k) from None


def _central_in_circle(reader: Reader, clear: list, obsc, k: int) -> bool:
    """Whether the obscuration is a central ``OBSC 0 r`` alone or inside a circular
    ``CLAP 0 R`` or ``FLAP`` (together: an annulus)."""
    if obsc.keyword != "OBSC" or reader.number(obsc, 0, k) != 0.0:
        return False
    if not clear:
        return True
    kind = clear[0].keyword
    return kind == "FLAP" or (kind == "CLAP" and reader.number(clear[0], 0, k) == 0.0)
