"""The sweep table of docs/tolerancing.md §4, rerun (a script, not a test).

Run from the repository root::

    python benchmarks/tolerancing_sweeps_table.py

Runs ``SWEEPS[name](layout, settings)`` for ``source_size``, ``delay_line``, ``baseline``
and ``reference_quality`` on ``configurations/examples/fizeau_0p5m.toml`` with
``Settings(n=256, pupil_samples=40)`` and prints the page's table: each sweep's wall time,
its x values, its measured curves and its expectation, retrieval errors in nm RMS (the unit
of the criterion everywhere on that page), delay tolerances in µm; then the growth of the
reference-quality errors at λ/4 PTV against none.
"""

from __future__ import annotations

import time

from tiwfs.analysis.bench.arguments import script_parser
from tiwfs.analysis.tolerancing.criterion import Settings
from tiwfs.analysis.tolerancing.sweeps import SWEEPS
from tiwfs.configurations.design_file import load_design

DESIGN = "configurations/examples/fizeau_0p5m.toml"
SETTINGS = Settings(n=256, pupil_samples=40)
NAMES = ("source_size", "delay_line", "baseline", "reference_quality")


def numbers(values, scale: float = 1.0, digits: int = 4) -> str:
    return ", ".join(f"{scale * v:.{digits}g}" for v in values)


def main() -> None:
    layout = load_design(DESIGN)
    print("| Sweep | x | measured | expected |")
    print("|---|---|---|---|")
    growth = {}
    for name in NAMES:
        start = time.perf_counter()
        sweep = SWEEPS[name](layout, SETTINGS)
        seconds = time.perf_counter() - start
        scale = 1e6 if name == "delay_line" else 1.0  # metres -> µm for the OPD tolerance
        unit = " µm" if name == "delay_line" else (" nm" if name != "source_size" else "")
        measured = "; ".join(
            f"{label}: {numbers(values, scale)}{unit}" for label, values in sweep.curves.items()
        )
        expected = "; ".join(
            f"{label}: {numbers(values, scale)}{unit}" for label, values in sweep.expected.items()
        )
        print(
            f"| `{name}` ({seconds:.1f} s) | {sweep.x_label} = {numbers(sweep.x, digits=3)} | "
            f"{measured} | {expected or '-'} |"
        )
        if name == "reference_quality":
            quarter = [round(4 * x, 9) for x in sweep.x].index(1.0)
            growth = {label: v[quarter] / v[0] - 1 for label, v in sweep.curves.items()}
        print(f"  finding: {sweep.finding}")
    print("growth at λ/4 PTV: " + ", ".join(f"{k} {100 * g:+.0f} %" for k, g in growth.items()))


if __name__ == "__main__":
    script_parser(__doc__).parse_args()  # no arguments; --help: the docstring
    main()
