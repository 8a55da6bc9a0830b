"""``tiwfs compare``: every sensor on the same wavefronts and the same photon budget."""

from __future__ import annotations

import argparse
import shlex
import time

from tiwfs.analysis.cli.options import count, number, output_folder
from tiwfs.analysis.cli.runner_options import add_runner_options, runner_errors, runner_options

#: The largest photon budget accepted: beyond it the Poisson draws lose integer precision.
MAX_PHOTONS = 1e15
#: The photon budgets of the default run and of ``--quick``.
DEFAULT_PHOTONS = (1e5, 1e6, 1e7, 1e8)
QUICK_PHOTONS = (1e6, 1e8)


def register(commands) -> None:
    """Add the command's parser to ``commands`` (an argparse sub-parsers action)."""
    compare = commands.add_parser(
        "compare",
        help="tiwfs beside Shack-Hartmann, Gerchberg-Saxton and phase diversity",
        description="Run every sensor on the same wavefronts (Table 1's cases, an 18-segment "
        "pupil, a defocus ramp) and photon budgets; print a table and write DIR/results.json "
        "and DIR/report.html. Each measurement is one trial of the study runner (--workers, "
        "--scheduler, --resume as for tiwfs tolerance), seeded by its place in the run: the "
        "same numbers on any executor.",
    )
    compare.add_argument(
        "--out", required=True, type=output_folder, help="output folder (made if missing)"
    )
    compare.add_argument(
        "--cases",
        nargs="+",
        help="case names: table1-case1..4, segments-A (A waves of piston), defocus-W (W waves "
        "PTV); default every case of the default run (or of --quick)",
    )
    compare.add_argument(
        "--photons",
        nargs="+",
        type=number(0, MAX_PHOTONS, low_included=False),
        help="photon budgets through the main pupil per measurement (default "
        f"{' '.join(f'{p:g}' for p in DEFAULT_PHOTONS)}; --quick "
        f"{' '.join(f'{p:g}' for p in QUICK_PHOTONS)})",
    )
    compare.add_argument(
        "--quick", action="store_true", help="a subset of cases and budgets (under a minute)"
    )
    compare.add_argument(
        "--seed", type=count(0, 2**63 - 1), default=15, help="noise seed of the whole run"
    )
    compare.add_argument(
        "--json", action="store_true", help="print results.json instead of the table"
    )
    compare.add_argument(
        "--frames",
        choices=("model", "fine"),
        default="model",
        help="who draws each row's frames: its reconstructor's own model (default), or a 3x "
        "finer pupil with pixel-integrated detectors and HCIPy's Shack-Hartmann, so that no "
        "reconstructor inverts the transform that made its frames (docs/comparison.md)",
    )
    add_runner_options(compare)
    compare.set_defaults(run=run)


def run(args: argparse.Namespace) -> int:
    """Run the comparison, write its files, print the table (or the JSON)."""
    import json

    from tiwfs.analysis.comparison.cases import DEFAULT_CASES, QUICK_CASES
    from tiwfs.analysis.comparison.harness import run_comparison
    from tiwfs.analysis.comparison.report import format_table, results_json, write_comparison
    from tiwfs.analysis.json_values import json_value

    cases = args.cases or (QUICK_CASES if args.quick else DEFAULT_CASES)
    photons = args.photons or (QUICK_PHOTONS if args.quick else DEFAULT_PHOTONS)
    start = time.perf_counter()
    sensors = None
    if args.frames == "fine":
        from tiwfs.analysis.comparison.independent_sensors import independent_sensors

        sensors = independent_sensors()
    with runner_errors():
        built, measurements = run_comparison(cases, photons, sensors, args.seed, args.out,
                                             **runner_options(args))  # fmt: skip
    # The run as a command line that repeats it, whatever started it (a shell, main(argv)).
    command = shlex.join(
        ["tiwfs", "compare", "--cases", *cases, "--photons", *(f"{p:.12g}" for p in photons),
         "--frames", args.frames, "--seed", str(args.seed), "--out", str(args.out)]
    )  # fmt: skip
    paths = write_comparison(args.out, built, measurements, args.seed, command)
    if args.json:
        print(json.dumps(json_value(results_json(built, measurements, args.seed)), indent=2))
    else:
        print(format_table(built, measurements))
        elapsed = time.perf_counter() - start
        print(f"{len(measurements)} measurements in {elapsed:.0f} s; wrote "
              f"{paths['report.html']} and {paths['results.json']}")  # fmt: skip
    return 0
