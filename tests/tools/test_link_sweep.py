"""tools/link_sweep.py: how a run ended and the table's counts come from the summaries."""

from __future__ import annotations

from .tool_module import load_tool

ls = load_tool("link_sweep")


def _row(condition="cmd_loss_60", **summary) -> dict:
    base = {"condition": condition, "controller": "LG-F/ID", "walk": {"distance_m": 1.0}, "falls": 0,
            "distance_m": 1.0, "final_mode": "BALANCING", "faults_seen": "", "watchdog_freezes": 0}
    return {**base, **summary}


def test_outcome_follows_the_summary():
    assert ls.outcome(_row()) == "walked"
    assert ls.outcome(_row(falls=1)) == "fell"
    assert ls.outcome(_row(distance_m=0.3, final_mode="SITTING")) == "stopped"
    assert ls.outcome(_row(distance_m=0.3, final_mode="WALKING")) == "unfinished"
    assert ls.outcome(_row(error="crashed")) == "error"
    # a run with an onset (link_change_walk): still walking at the end or not
    assert ls.outcome(_row(distance_m=0.1, walking_at_end=True)) == "walked"
    assert ls.outcome(_row(distance_m=0.1, walking_at_end=False)) == "stopped"


def test_summary_counts_runs_flags_and_times():
    rows = [_row(distance_m=0.0, final_mode="SITTING", faults_seen="ROBOT_FROZEN,LINK_LOST",
                 link_fault_after_s=0.8, stopped_walking_after_s=1.0, distance_after_onset_m=0.1),
            _row(falls=1, distance_m=0.5, link_fault_after_s=None, distance_after_onset_m=0.3),
            _row(condition="none")]
    lines = {(s["condition"], s["controller"]): s for s in ls.summarise(rows)}
    s = lines[("cmd_loss_60", "LG-F/ID")]
    assert (s["runs"], s["walked"], s["fell"], s["stopped"], s["link_flagged"]) == (2, 0, 1, 1, 1)
    assert s["mean_distance_m"] == 0.2 and s["mean_flag_after_s"] == 0.8 and s["mean_stop_after_s"] == 1.0
    assert lines[("none", "LG-F/ID")]["walked"] == 1
    assert set(ls.CONDITIONS) >= {"cmd_loss_20", "state_loss_20", "latency_20ms_jitter_5ms", "cmd_loss_60",
                                  "state_loss_60"}
