"""Ray-traced layouts of the telescope-interferometer (Fizeau, intermediate, Michelson).

Not built yet: the Fourier engine (:mod:`optics`) comes first.  See docs/architecture.md.
"""
