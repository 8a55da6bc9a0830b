"""Retrieval options: one checked object, each bad value named with its limit."""

import dataclasses
import math

import pytest

from tiwfs.optics.retrieval.options import RetrievalOptions


@pytest.mark.parametrize(
    ("field", "value", "message"),
    [
        ("unwrap", "goldstein", "unwrap must be one of .* got 'goldstein'"),
        ("apodization", 1.5, "apodization must be 'auto' or lie in \\[0, 1\\], got 1.5"),
        ("apodization", -0.1, "apodization must be 'auto' or lie in \\[0, 1\\], got -0.1"),
        ("apodization", "hann", "apodization must be 'auto' or lie in \\[0, 1\\], got 'hann'"),
        (
            "regularization",
            -1.0,
            "regularization must be 'auto', 'wiener', 'discrepancy' or a finite number >= 0",
        ),
        ("regularization", math.inf, "regularization must be .* got inf"),
        ("regularization", "tikhonov", "regularization must be .* got 'tikhonov'"),
        ("tolerance", 0.0, "tolerance must lie in \\(0, 1\\), got 0.0"),
        ("tolerance", 1.5, "tolerance must lie in \\(0, 1\\), got 1.5"),
        ("max_iterations", 0, "max_iterations must be >= 1, got 0"),
        ("reference_tilt", (1e-6,), "reference_tilt must be two finite slopes"),
        ("reference_tilt", (0.0, math.nan), "reference_tilt must be two finite slopes"),
        ("kernel_margin", -1.0, "kernel_margin must be a finite number >= 0, got -1.0"),
        ("fft_backend", "mkl", "fft_backend must be one of .* got 'mkl'"),
        ("max_condition", 0.5, "max_condition must be a finite number >= 1, got 0.5"),
    ],
)
def test_a_bad_value_is_named_with_its_limit(field, value, message):
    with pytest.raises(ValueError, match=message):
        RetrievalOptions(**{field: value})


def test_options_are_frozen_and_hold_si_floats():
    options = RetrievalOptions(reference_tilt=(1, 0))
    assert options.reference_tilt == (1.0, 0.0)
    assert all(isinstance(v, float) for v in options.reference_tilt)
    with pytest.raises(dataclasses.FrozenInstanceError):
        options.unwrap = "none"
    # A changed copy is checked again.
    with pytest.raises(ValueError, match="tolerance"):
        dataclasses.replace(options, tolerance=2.0)


def test_an_unknown_option_is_named():
    with pytest.raises(TypeError, match="tolerence"):
        RetrievalOptions(tolerence=1e-3)
