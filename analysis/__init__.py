"""Studies built on the engine: the paper's cases, tolerancing, reports and the command line.

One job: answer design questions with :mod:`tiwfs.optics` (the Fourier engine and ray tracer)
and :mod:`tiwfs.configurations` (the ray-traced layouts), which never import this package.
Subpackages: :mod:`~tiwfs.analysis.paper` (Table 1, the noise curve, the phase-shift study),
:mod:`~tiwfs.analysis.tolerancing` (tolerance studies and layout trades),
:mod:`~tiwfs.analysis.execution` (the Monte Carlo trial runner),
:mod:`~tiwfs.analysis.optimization` (design optimisation, ``tiwfs optimize``),
:mod:`~tiwfs.analysis.reporting` (HTML reports), :mod:`~tiwfs.analysis.bench` (engine
timings) and :mod:`~tiwfs.analysis.cli` (the ``tiwfs`` command); :mod:`~tiwfs.analysis.json_values`
is the one conversion of results to JSON (NaN and inf become ``null``) that the trial store
and the reports share.  :mod:`~tiwfs.analysis.comparison` sets the sensor beside
Shack-Hartmann and focal-plane phase retrieval (``tiwfs compare``).

``tiwfs`` itself is a namespace package without attributes, so the installed version is
``tiwfs.analysis.__version__``, the same as ``importlib.metadata.version("tiwfs")`` (read on
first use) and ``tiwfs --version``.
"""

__all__ = [
    "bench",
    "cli",
    "comparison",
    "execution",
    "json_values",
    "optimization",
    "paper",
    "reporting",
    "tolerancing",
]


def __getattr__(name: str) -> str:
    # PEP 562: reading the distribution metadata costs ~50 ms, too much for ``tiwfs --help``.
    if name == "__version__":
        from importlib.metadata import version

        return version("tiwfs")
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
