"""The forward-model bench: what it reports (the floor, HCIPy when installed), never how fast
the machine is."""

import sys

import pytest

from tiwfs.analysis.bench.forward import format_forward, forward_bench


def test_forward_bench_reports_the_floor_and_hcipys_same_frame():
    pytest.importorskip("hcipy")
    report = forward_bench(rounds=1)
    assert report["rounds"] == 1
    assert report["tiwfs_ms"] > 0 and report["floor_ms"] > 0
    assert report["one_thread_cpu_ratio"] > 0
    peer = report["hcipy"]
    # HCIPy's matrix Fourier transform, which shares no code with ours, gives the same frame:
    # the timing is of the same image.
    assert peer["mismatch"] < 1e-5
    assert peer["speed_ratio"] > 0  # a number, not NaN
    text = "\n".join(format_forward(report))
    assert f"HCIPy {peer['version']}" in text and "x slower" in text


def test_forward_bench_without_hcipy_says_so(monkeypatch):
    monkeypatch.setitem(sys.modules, "hcipy", None)  # import hcipy now raises ImportError
    report = forward_bench(rounds=1)
    assert report["hcipy"] is None
    lines = format_forward(report)
    assert lines[-1] == "HCIPy not installed: no forward-model peer timed"
    assert "of one complex64 fft2 of the frame" in lines[0]


def test_forward_bench_rejects_fewer_than_one_round():
    with pytest.raises(ValueError, match="rounds must be >= 1, got 0"):
        forward_bench(rounds=0)
