"""tools/load_transfer.py: the load moved between the feet at lift-offs and touch-downs."""

from __future__ import annotations

import pytest

from .tool_module import load_tool


@pytest.fixture(scope="module")
def load_transfer():
    return load_tool("load_transfer")


@pytest.mark.slow
def test_the_lifting_foot_is_unloaded_before_it_lifts(load_transfer, tmp_path):
    """LG-F/ID, 0.3 m on flat ground, with a transfer of 40 ms and with the paper's switch
    (load_transfer_s 0, as configured): with it the lifting foot carries a few per cent of the weight in its
    last period on the ground and the predicted forces change less at the stance changes; with
    the switch it carries about a third (docs/planning.md, "Load transfer")."""
    ramped = load_transfer.measure("LG-F/ID", "flat", 0.3, 0, {"load_transfer_s": 0.04})
    switched = load_transfer.measure("LG-F/ID", "flat", 0.3, 0, {"load_transfer_s": 0.0})
    assert ramped["stance_changes"] > 10 and switched["stance_changes"] > 10  # it walked
    assert ramped["lifting_share"]["mean"] < 0.1 < 0.2 < switched["lifting_share"]["mean"]
    assert ramped["predicted_jump_N"]["p50"] < 0.5 * switched["predicted_jump_N"]["p50"]
    assert load_transfer.main(["--distance", "0.1", "--set", "load_transfer_s=0.04",
                               "--out", str(tmp_path / "lt.json")]) == 0
    assert (tmp_path / "lt.json").stat().st_size > 100
