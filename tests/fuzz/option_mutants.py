"""A seeded mutation generator of ``tiwfs`` command lines, for the fuzz test of the parsers.

Each mutant is a small valid command line (``simulate``, ``retrieve``, ``noise-curve``,
``trace``, ``layout``, ``examples``) with one to three options given a value a careful
adversary would type: NaN, infinities, huge, negative, zero, fractional where a count is
meant, a bare number where a length is meant, a wrong unit, text, an inverted range, a path
that is missing, a folder or a file of the wrong kind.
"""

from __future__ import annotations

import random
from collections.abc import Iterator

#: Values an adversary types, ``{tmp}`` standing for a scratch folder.
VALUES = (
    "nan", "-nan", "inf", "-inf", "1e300", "-1e300", "1e-300", "0", "-0", "-1", "2.5", "1e9",
    "128.5", "632.8", "632.8 nm", "1 s", "-6 nm", "2 um", "1 m", "abc", "", "4=nan", "0=1",
    "x=1", "4", "1e999", "9" * 30, "{tmp}", "{tmp}/absent.fits", "{tmp}/notes.txt",
)  # fmt: skip

#: Per command: the valid base command line and the options whose value is mutated
#: (``{frame}`` is a small valid frame, ``{tmp}`` a scratch folder, ``{root}`` the
#: repository).  Run them from the scratch folder: a value such as ``abc`` given to ``--out``
#: or ``--plot`` is a relative path, written there.
COMMANDS = {
    "simulate": (
        ["simulate", "--out", "{tmp}/f.fits", "--n", "128", "--pupil-samples", "24"],
        ["--n", "--pupil-samples", "--wavelength", "--focal-length", "--pupil-diameter",
         "--reference-diameter", "--baseline", "--baseline-angle", "--amplitude-ratio",
         "--zernike", "--reference-zernike", "--obscuration", "--spiders", "--spider-width",
         "--segments", "--segment-gap", "--oversample", "--bandwidth", "--spectral-samples",
         "--photons", "--magnitude", "--exposure", "--throughput", "--filter-width", "--qe",
         "--read-noise", "--dark-current", "--full-well", "--gain", "--adc-bits", "--bias",
         "--seed", "--phase-steps", "--wfe", "--out", "--crpix", "--wavelength-limits"],
    ),
    "retrieve": (
        ["retrieve", "{frame}"],
        ["--out", "--apodization", "--pixel-pitch", "--wavelength", "--focal-length",
         "--pupil-diameter", "--reference-diameter", "--baseline", "--baseline-angle",
         "--crpix", "--obscuration", "--spiders", "--spider-width", "--segments",
         "--segment-gap", "--wavelength-limits"],
    ),
    "noise-curve": (
        ["noise-curve", "--out", "{tmp}/nc", "--min-photons", "8", "--max-photons", "8",
         "--points", "1", "--seeds", "1"],
        ["--min-photons", "--max-photons", "--points", "--seeds", "--read-noise", "--case"],
    ),
    "trace": (
        ["trace", "{root}/optics/raytrace/examples/singlet.toml"],
        ["--field-angle", "--wavelength", "--terms", "--glass-catalogue", "--export-zmx",
         "--plot", "--wavelength-limits"],
    ),
    "layout": (
        ["layout", "{root}/configurations/examples/fizeau_0p5m.toml"],
        ["--terms", "--export-prescriptions", "--wavelength-limits"],
    ),
    "examples": (["examples", "--out", "{tmp}/ex"], ["--out"]),
}  # fmt: skip

#: Options that take two values.
PAIRS = {"--crpix", "--wavelength-limits"}


def option_mutants(count: int, seed: int) -> Iterator[list[str]]:
    """``count`` mutated command lines (placeholders unfilled), the same for the same
    ``seed``; a base command's later option replaces its earlier value (argparse keeps the
    last)."""
    rng = random.Random(seed)
    for _ in range(count):
        base, options = COMMANDS[rng.choice(sorted(COMMANDS))]
        argv = list(base)
        for option in rng.sample(options, k=min(len(options), rng.randint(1, 3))):
            values = [rng.choice(VALUES) for _ in range(2 if option in PAIRS else 1)]
            argv += [option, *values]
        yield argv
