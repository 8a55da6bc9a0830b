"""The sensor study's Fig 2.1 (laws against their sweeps): one fitted line per measured series,
each the law at that series' parameter, each in the legend."""

import numpy as np

from tiwfs.analysis.optimization.sensor.laws import SensorLaws
from tiwfs.analysis.optimization.sensor.report import laws_figure

#: Coefficients of the order docs/optimization.md gives, a reference-arm share large enough
#: that the two B/R series' laws differ visibly.
LAWS = SensorLaws(
    a=71.2e-9, p=1.33, w0=40e-9, e=2.0, c=-1.0, gamma=0.5, beta=29.5e-9, q=1.19, nu=0.1,
    kappa=0.78, s=0.013,
    samples={
        "rim": {"rho": [0.05, 0.1, 0.2, 0.05, 0.1, 0.2], "b": [3.4] * 3 + [4.5] * 3,
                "rms": [1.4e-9, 3.7e-9, 8.2e-9, 1.4e-9, 3.7e-9, 7.9e-9]},
        "bandwidth": {"bf": [0.1, 0.2, 0.4], "excess": [1.6e-9, 4e-9, 10e-9]},
        "photon_noise": {"photons": [1e6, 1e7, 1e6, 1e7], "rho": [0.05, 0.05, 0.1, 0.1],
                         "ratio": [0.72, 0.68, 0.76, 0.8]},
    },
)  # fmt: skip


def _legend(axes) -> list[str]:
    return [text.get_text() for text in axes.get_legend().get_texts()]


def test_the_rim_panel_draws_and_names_the_law_at_each_series_b():
    rim = laws_figure(LAWS).axes[0]
    fitted = [line for line in rim.lines if line.get_label().startswith("fitted")]
    assert [line.get_label() for line in fitted] == [
        "fitted law, B/R = 3.4",
        "fitted law, B/R = 4.5",
    ]
    assert {"fitted law, B/R = 3.4", "fitted law, B/R = 4.5"} <= set(_legend(rim))
    for line, b in zip(fitted, (3.4, 4.5), strict=True):
        rho = np.asarray(line.get_xdata())
        law = np.hypot(71.2e-9 * rho**1.33, 0.5 * 40e-9 * rho**2.0 * b**-1.0)
        np.testing.assert_allclose(line.get_ydata(), law * 1e9, rtol=1e-12)
    # Each fitted line in its series' colour.
    measured = [line for line in rim.lines if line.get_label().startswith("measured")]
    assert [m.get_color() for m in measured] == [f.get_color() for f in fitted]


def test_the_photon_noise_panel_names_the_law_at_each_series_rho():
    noise = laws_figure(LAWS).axes[2]
    fitted = [line for line in noise.lines if line.get_label().startswith("fitted")]
    assert len(fitted) == 2 and all(label in _legend(noise) for label in
                                    (f.get_label() for f in fitted))  # fmt: skip
    for line, rho in zip(fitted, (0.05, 0.1), strict=True):
        np.testing.assert_allclose(line.get_ydata(), 0.78 * rho**0.013)
