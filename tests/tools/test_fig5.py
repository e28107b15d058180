"""tools/fig5.py: the paper's Fig. 5 from a short lockstep walk."""

from __future__ import annotations

import pytest

from .tool_module import load_tool


@pytest.fixture(scope="module")
def fig5():
    return load_tool("fig5")


@pytest.mark.slow
def test_low_gains_with_inverse_dynamics_are_mostly_feedforward(fig5, tmp_path):
    """LG-F/ID over 1.5 s of a flat walk: the feedforward carries the knee (the paper's Fig. 5
    shows it about three times the feedback), and the figure is written."""
    r = fig5.record("LG-F/ID", 1.0, 1.0, 1.5, 0)
    assert r["t"][-1] >= 0.9 * 1.5 and len(r["t"]) > 100  # LD_STATE at 100 Hz
    assert r["knee_ratio"] > 1.5 and r["all_ratio"] > 1.0
    assert r["knee_tracking_rms_deg"] < 10.0  # it walks: the knee follows its reference
    fig5.plot(r, tmp_path / "fig5.png")
    assert (tmp_path / "fig5.png").stat().st_size > 20_000
