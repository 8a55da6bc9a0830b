"""An optimised state written as a design file's ``[perturbation]`` table (the layout and
realignment studies' ``design.toml``: ``tiwfs layout``, ``simulate``, ``tolerance`` and
``trade`` read it as is)."""

from __future__ import annotations

from collections.abc import Mapping

from tiwfs.optics.io.toml_input import SHORTEST


def perturbation_text(
    layout, values: Mapping[str, float], comment: str = "The optimised state (tiwfs optimize)."
) -> str:
    """The ``[perturbation]`` table of ``values`` (SI), each written in its own unit, under
    the line ``# comment``: appended to a design file's text, ``tiwfs layout`` reads it."""
    entries = []
    for name, value in values.items():
        # The design reader refuses a non-zero length under SHORTEST (1e-12 m): what a solve
        # leaves below it is the zero it converged to.
        value = 0.0 if abs(value) < SHORTEST else value
        unit = layout.degrees_of_freedom[name].unit.to_string()
        entries.append(f'{name} = "{value:.12g} {unit}"' if unit else f"{name} = {value:.12g}")
    return f"\n# {comment}\n[perturbation]\n" + "\n".join(entries) + "\n"
