"""``tiwfs layout``: a layout's first-order data, C_A, arm WFEs and 3-D views."""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from tiwfs.analysis.cli.file_kinds import check_kind
from tiwfs.analysis.cli.options import (
    bounded_length,
    limits,
    output_file,
    output_folder,
    terms_option,
    wavelength_limits_option,
)


def register(commands) -> None:
    """Add the command's parser to ``commands`` (an argparse sub-parsers action)."""
    layout = commands.add_parser(
        "layout",
        help="a layout design: first-order data, C_A, arm WFEs, OPD between arms",
        description="Exit status 1 where the path actuator cannot zero the OPD between arms "
        "(the summary marks it OUT OF RANGE), 2 on bad input.",
    )
    layout.add_argument("design", help="layout design TOML")
    layout.add_argument("--json", action="store_true", help="the summary as JSON (SI units)")
    terms_option(layout)
    layout.add_argument(
        "--at-wavelength",
        type=bounded_length("--at-wavelength"),
        nargs="+",
        metavar="LENGTH",
        help="the built layout seen at these wavelengths (its lenses keep the shape solved at "
        "the design wavelength): one summary each, for chromatic checks",
    )
    wavelength_limits_option(layout)
    layout.add_argument(
        "--render", type=output_file, metavar="PNG", help="3-D render of the layout and rays"
    )
    layout.add_argument(
        "--export", type=output_file, metavar="GLB", help="3-D scene (GLB or STL by suffix)"
    )
    layout.add_argument(
        "--export-prescriptions",
        type=output_folder,
        metavar="DIR",
        help="write each arm (main, reference) as a tiwfs trace TOML and a .zmx file",
    )
    layout.set_defaults(run=run)


def run(args: argparse.Namespace) -> int:
    """Print the layout's summary (text or JSON) and write the 3-D views asked for."""
    from tiwfs.configurations.design_file import load_design
    from tiwfs.configurations.summary import format_layout_summary

    check_kind(args.design, "layout design")
    layout = load_design(args.design, limits(args))
    seen = [layout.at_wavelength(w) for w in args.at_wavelength] if args.at_wavelength else []
    summaries = [built.summary(terms=args.terms) for built in seen or [layout]]
    written = []
    if args.render or args.export:
        from tiwfs.configurations import geometry3d  # pyvista and vtk only when asked for

        if args.render:
            title = (
                f"{Path(args.design).name}: {layout.KIND} layout, rays at "
                f"{layout.arms.wavelength * 1e9:.1f} nm"
            )
            written.append(geometry3d.render_layout(layout.arms, Path(args.render), title=title))
        if args.export:
            written.append(geometry3d.export_layout(layout.arms, Path(args.export)))
    if args.export_prescriptions:
        written += export_arms(layout.arms, Path(args.export_prescriptions))
    if args.json:  # one summary, or a list of them with --at-wavelength
        print(json.dumps(summaries if seen else summaries[0], indent=2))
    else:
        print("\n\n".join(format_layout_summary(summary) for summary in summaries))
    for path in written:
        print(f"wrote {path}", file=sys.stderr if args.json else sys.stdout)
    return _delay_line_check(summaries)


def _delay_line_check(summaries: list[dict]) -> int:
    """1 (and the wavelengths named on stderr) where the path actuator cannot zero the OPD
    between arms, 0 where it can at every wavelength shown: the exit status says what the
    OUT OF RANGE mark says, so that a script or CI job running ``tiwfs layout`` sees it."""
    failed = [s for s in summaries if not s["zeroing_setting"]["in_range"]]
    if not failed:
        return 0
    where = ", ".join(
        f"{s['wavelength'] * 1e9:.2f} nm ({s['zeroing_setting']['residual']:.2g} m left)"
        for s in failed
    )
    name = failed[0]["zeroing_setting"]["name"]
    print(
        f"tiwfs layout: {name} cannot zero the OPD between arms within its stroke at {where}",
        file=sys.stderr,
    )
    return 1


def export_arms(arms, folder: Path) -> list[Path]:
    """``main.toml``, ``main.zmx``, ``reference.toml`` and ``reference.zmx`` in ``folder``."""
    from tiwfs.optics.raytrace.files.prescription_export import write_prescription
    from tiwfs.optics.raytrace.files.zemax_export import write_zmx

    folder.mkdir(parents=True, exist_ok=True)
    written = []
    for name in ("main", "reference"):
        system = getattr(arms, name)
        written.append(write_prescription(system, folder / f"{name}.toml"))
        written.append(write_zmx(system, folder / f"{name}.zmx"))
    return written
