"""Freeform surface shapes, beside the rotationally symmetric :class:`Shape` and the
:class:`Toroid`: :mod:`.zernike_sag`, a conic plus Fringe Zernike terms (OpticStudio's
``FZERNSAG``)."""

from tiwfs.optics.raytrace.freeform.zernike_sag import ZernikeSag

__all__ = ["ZernikeSag"]
