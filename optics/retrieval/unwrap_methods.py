"""The names of the phase-unwrapping methods, in a module light enough for ``tiwfs --help``.

:mod:`tiwfs.optics.retrieval.unwrap` (the algorithms),
:class:`tiwfs.optics.retrieval.retriever.Retriever` (its ``unwrap`` option) and the command line's
``--unwrap`` choices all read this one tuple; the algorithm modules import scipy and scikit-image,
which the argument parser must not wait for.

* ``"auto"``: quality-guided when the wrapped map has phase jumps, otherwise none;
* ``"quality"``: quality-guided unwrapping (scikit-image, Herraez et al. 2002);
* ``"least-squares"``: weighted least squares (Ghiglia & Romero 1994), made congruent;
* ``"none"``: the wrapped phase as it is.
"""

__all__ = ["UNWRAP_METHODS"]

#: Every accepted unwrapping method, ``"auto"`` (the default) first.
UNWRAP_METHODS: tuple[str, ...] = ("auto", "quality", "least-squares", "none")
