"""tools/fuzz.py: the verdict of a row follows its measurements; the table renders every row."""

from __future__ import annotations

import pytest

from .tool_module import load_tool

fz = load_tool("fuzz")


def _row(**over) -> dict:
    row = dict(channel="LD_STATE", phase="walking", packets=1000, duration_s=0.5, kinds={"flip": 1000},
               tick_rate_hz=99.0, tick_rate_before_hz=100.0, tick_rate_min_hz=98.0, max_tick_period_ms=12.0,
               max_status_gap_ms=12.0, statuses_lost=0,
               deadline_misses=0, daemon_rejected=900, late_commands=0, refused_states=0,
               modes=["WALKING"], faults_seen=["BAD_INPUT"], safe_ticks=0, robot_freezes=0, fell=False,
               daemon_alive=True, sim_alive=True, commands_checked=50, commands_out_of_limits=0,
               daemon_dropped_by_reason={"LD_STATE": {"truncated": 900}}, robot_dropped_by_reason={},
               daemon_cpu_before=0.3, daemon_cpu_during=0.4)
    row.update(over)
    return row


@pytest.mark.parametrize("over, verdict", [
    ({}, "ok"),
    ({"fell": True}, "BUG"),
    ({"daemon_alive": False}, "BUG"),
    ({"commands_out_of_limits": 1}, "BUG"),
    ({"tick_rate_min_hz": 80.0}, "BUG"),
    ({"tick_rate_min_hz": 80.0, "tick_rate_before_hz": 85.0}, "ok"),  # the machine, not the fuzz
    ({"max_tick_period_ms": 45.0}, "BUG"),
    # the fuzzer's own listener stalled and lost statuses; the daemon's ticks were on time
    ({"max_status_gap_ms": 2700.0, "statuses_lost": 40}, "ok"),
    ({"modes": ["WALKING", "SAFE"]}, "ok"),
    ({"modes": ["BALANCING"]}, "BUG"),
])
def test_the_verdict_follows_the_measurements(over, verdict):
    assert fz.verdict(fz._measure(_row(**over)))[0] == verdict


def test_the_table_has_a_line_per_row():
    lines = fz.markdown([_row(), _row(phase="standing", fell=True)]).splitlines()
    assert len(lines) == 4 and lines[2].endswith("**ok** |") and "**BUG**: fell" in lines[3]
    assert "truncated=900" in lines[2]


def test_a_row_whose_rig_could_not_walk_is_a_bug():
    row = {"channel": "LD_STATE", "phase": "walking", "error": "not WALKING 10 s after START"}
    assert fz.row_verdict(row)[0] == "BUG" and fz.row_verdict(_row())[0] == "ok"
    assert "**BUG**: not WALKING" in fz.markdown([row]).splitlines()[-1]
