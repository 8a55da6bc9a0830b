"""The paper's 0.5 m F/10 Ritchey-Chretien with B = 1 m, in each layout."""

from tiwfs.configurations.fizeau import FizeauLayout
from tiwfs.configurations.intermediate import IntermediateLayout
from tiwfs.configurations.michelson import MichelsonLayout
from tiwfs.configurations.telescope import Telescope
from tiwfs.optics.pupil.support import PupilSupport

HENE = 632.8e-9
SCOPE = Telescope.design(0.5, 5.0, 1.25, 0.25, support=PupilSupport(obscuration=0.25))
PAPER = {"telescope": SCOPE, "baseline": 1.0, "reference_radius": 0.025}


def fizeau(**kwargs) -> FizeauLayout:
    return FizeauLayout(**{**PAPER, **kwargs})


def intermediate(**kwargs) -> IntermediateLayout:
    return IntermediateLayout(**{**PAPER, **kwargs})


def michelson(**kwargs) -> MichelsonLayout:
    return MichelsonLayout(**{**PAPER, **kwargs})
