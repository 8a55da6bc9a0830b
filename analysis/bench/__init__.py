"""Timings of the engine on this machine (``tiwfs bench``): measured, never asserted.

:mod:`~tiwfs.analysis.bench.engine` times the forward model, the retrievers and the
unwrappers on the paper's case 1 frame and formats the table;
:mod:`~tiwfs.analysis.bench.forward` the forward model against its FFT floor and HCIPy (if
installed), in one run;
:mod:`~tiwfs.analysis.bench.raytrace` the ray-trace throughput (and Optiland's, if installed);
:mod:`~tiwfs.analysis.bench.tolerance` the Monte Carlo trial rate;
:mod:`~tiwfs.analysis.bench.timing` the repeated-call timer they share;
:mod:`~tiwfs.analysis.bench.arguments` the command line of the ``benchmarks/`` scripts.
"""

__all__ = ["arguments", "engine", "forward", "raytrace", "timing", "tolerance"]
