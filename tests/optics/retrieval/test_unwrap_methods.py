"""The one list of unwrapping methods: each name does what its description says."""

import subprocess
import sys

import numpy as np
import pytest

from tiwfs.optics.retrieval import options as retrieval_options
from tiwfs.optics.retrieval import unwrap
from tiwfs.optics.retrieval.unwrap_methods import UNWRAP_METHODS


def test_one_list_serves_the_unwrapper_and_the_retriever():
    assert UNWRAP_METHODS == ("auto", "quality", "least-squares", "none")
    assert unwrap.METHODS is UNWRAP_METHODS
    assert retrieval_options.UNWRAP_METHODS is UNWRAP_METHODS


@pytest.mark.parametrize("method", UNWRAP_METHODS)
def test_every_listed_method_unwraps_or_keeps_a_ramp(method):
    y, x = np.mgrid[-20:21, -20:21]
    mask = x**2 + y**2 <= 20**2
    truth = 0.5 * x  # 20 rad across: wrapped several times
    wrapped = np.angle(np.exp(1j * truth))
    result, used = unwrap.unwrap(wrapped, mask, method)
    if method == "none":
        np.testing.assert_allclose(result[mask], wrapped[mask])
        return
    assert used == ("quality" if method == "auto" else method)
    offset = result[mask] - truth[mask]
    np.testing.assert_allclose(offset, offset[0], atol=1e-9)  # truth up to one constant
    assert offset[0] / (2 * np.pi) == pytest.approx(round(offset[0] / (2 * np.pi)), abs=1e-9)


def test_the_list_loads_without_numpy():
    code = "import sys, tiwfs.optics.retrieval.unwrap_methods; print('numpy' in sys.modules)"
    loaded = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert loaded.stdout.strip() == "False", loaded.stderr
