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


def test_an_outage_is_a_run_per_onset_and_seed_labelled_with_its_length():
    runs = ls.plan_runs(["state_outage"], ["LG-F/ID", "HG-PD"], [0, 1], 2.0, onsets=[1.0, 1.13],
                        run_s=3.0, change_s=0.3)
    assert len(runs) == 8 and len({r.key for r in runs}) == 8  # resumable: every run its own key
    assert {r.tags["condition"] for r in runs} == {"state_outage for 0.3 s"}
    assert {(r.tags["onset_s"], r.tags["change_s"], r.tags["run_s"]) for r in runs} == {
        (1.0, 0.3, 3.0), (1.13, 0.3, 3.0)}
    assert runs[0].walk["sim_overrides"] == {"link.to_host.loss": 0.999999}
    # without an onset the link is so from the start: no onset tags
    assert ls.plan_runs(["none"], ["HG-PD"], [0], 1.0)[0].tags == {"condition": "none"}


def test_the_tilt_after_the_onset_is_averaged_and_its_largest_kept():
    rows = [_row(condition="state_outage for 0.3 s", walking_at_end=True, max_tilt_after_onset_deg=4.0),
            _row(condition="state_outage for 0.3 s", walking_at_end=True, max_tilt_after_onset_deg=8.0)]
    s = ls.summarise(rows)[0]
    assert (s["mean_max_tilt_deg"], s["max_tilt_deg"]) == (6.0, 8.0)
    assert ls.summarise([_row()])[0]["max_tilt_deg"] is None
