"""tools/terrain_report.py and tools/terrain_sweep.py: the pass test and the tables on synthetic
rows, and one short real run of each (lockstep over memq://, a few seconds).

Smoke tests of the tools: what the walking achieves on each terrain is their output, not
asserted here; the walks themselves are tested in tests/test_walking.py.
"""

from __future__ import annotations

import argparse
import json

import pytest

from lddaemon.harness import campaign
from sim_robot.scenarios import GOAL_PAST_M, load_scenario, scenario_names

from .tool_module import load_tool

report = load_tool("terrain_report")
sweep = load_tool("terrain_sweep")


def row(passed=True, **kw) -> dict:
    base = {"falls": 0, "reached": True, "final_position_error_m": 0.01, "mean_speed_mps": 0.08,
            "foothold_error_mm": 10.0}
    if not passed:
        base.update(falls=1, reached=False)
    return {**base, **kw}


def test_a_pass_needs_no_fall_the_goal_reached_and_truth_near_it():
    assert report.judge(row())
    assert not report.judge(row(falls=1))
    assert not report.judge(row(reached=False))
    assert not report.judge(row(final_position_error_m=report.PASS_POSITION_TOL_M + 0.001))
    assert not report.judge(row(final_position_error_m=None))
    assert not report.judge({"controller": "HG-PD", "error": "RuntimeError: boom"})


def test_summary_counts_passes_and_averages_per_scenario_and_controller():
    rows = [dict(row(), scenario="step", controller="LG-F/ID", passed=True),
            dict(row(mean_speed_mps=0.04, foothold_error_mm=None), scenario="step", controller="LG-F/ID",
                 passed=False),
            dict(row(), scenario="gap", controller="HG-PD", passed=True)]
    s = report.summarise(rows)
    assert [(x["scenario"], x["controller"], x["passes"]) for x in s] == [
        ("step", "LG-F/ID", "1/2"), ("gap", "HG-PD", "1/1")]
    assert s[0]["mean_speed_mps"] == pytest.approx(0.06) and s[0]["foothold_error_mm"] == 10.0
    # 1 of 2 says little: the Wilson interval over the seeds; 1 of 1 is not certainty either.
    assert (s[0]["pass_rate_95ci"], s[1]["pass_rate_95ci"]) == ("0.09-0.91", "0.21-1.00")


def test_the_table_counts_falls_and_safe_stops_and_can_be_made_from_a_saved_report(tmp_path, capsys):
    rows = [dict(row(falls=1), scenario="gap", controller="LG-F/ID", passed=False),
            dict(row(walk_reason="blocked: leg FL: no foothold"), scenario="gap", controller="LG-F/ID",
                 passed=False)]
    s = report.summarise(rows)[0]
    assert (s["passes"], s["fell"], s["blocked"]) == ("0/2", 1, 1)
    saved = tmp_path / "report.json"
    saved.write_text(json.dumps(rows))
    assert report.main(["--table-from", str(saved)]) == 0
    assert "| gap | LG-F/ID | 0/2 | 1 | 1 |" in capsys.readouterr().out


def test_the_runs_go_to_every_scenarios_goal_with_the_overrides():
    runs = report.plan_runs(scenario_names(), report.DEFAULT_CONTROLLERS, report.DEFAULT_SEEDS)
    assert len(runs) == len(scenario_names()) * 2 * 5 == len({r.key for r in runs})
    assert {r.scenario for r in runs} == set(scenario_names())
    assert all(tuple(r.walk["goal"]) == load_scenario(r.scenario).goal_pose for r in runs)
    (gap,) = report.plan_runs(["gap"], ["HG-PD"], [0], {"features.gap.width": 0.2})
    assert gap.walk["goal"][0] == pytest.approx(0.35 + 0.2 + GOAL_PAST_M)
    assert gap.scenario_overrides == {"features.gap.width": 0.2}
    assert gap.kwargs()["scenario_overrides"] == {"features.gap.width": 0.2}


def test_sweep_findings_largest_passing_and_largest_with_all_below():
    # Rows as the campaign gives them (campaign.flat_row: each with its own run key), from
    # the sweep's own runs: grouped by the run key, every value read "0/1" or "1/1".
    args = argparse.Namespace(controllers=["LG-F/ID"], seeds=[0, 1], speed=0.08, max_sim_s=None,
                              planner_overrides=[])
    runs = sweep.plan_sweep("step", (0.03, 0.05, 0.07, 0.09, 0.11), args)
    passes = {0.03: 2, 0.05: 2, 0.07: 1, 0.09: 2, 0.11: 0}
    rows = [{**campaign.flat_row({"key": run.key, "run": run.spec(), "summary": {}}),
             "passed": run.seed < passes[run.tags["value"]]} for run in runs]
    (f,) = sweep.findings(rows)
    assert f["largest_passing"] == 0.09 and f["largest_all_below"] == 0.05
    assert f["passes"] == "0.03: 2/2, 0.05: 2/2, 0.07: 1/2, 0.09: 2/2, 0.11: 0/2"
    assert f["feature"] == "features.platform.height"
    (none,) = sweep.findings([dict(sweep="gap", controller="HG-PD", feature="k", value=0.1, passed=False)])
    assert none["largest_passing"] is None and none["largest_all_below"] is None


def test_sweeps_name_real_scenario_keys():
    for scenario, key, values in sweep.SWEEPS.values():
        for v in values:
            load_scenario(scenario, {key: v})  # the key exists and every value is valid geometry


def test_one_short_report_run(tmp_path):
    out = tmp_path / "report.json"
    assert report.main(["--memq", "--scenarios", "flat", "--controllers", "LG-F/ID", "--seeds", "0",
                        "--set", "goal.x=0.25", "--out", str(out), "--progress", "plain"]) == 0
    (r,) = json.loads(out.read_text())
    (logged,) = [a for a in campaign.read_log(out.with_suffix(".jsonl"))[1]]  # the campaign's log
    assert logged["key"] == r["key"] and logged["summary"]["final_trunk_x_m"] == r["final_trunk_x_m"]
    assert "error" not in r, r["error"]
    assert r["scenario"] == "flat" and r["goal"] == [0.25, 0.0, 0.0] and r["passed"] == report.judge(r)
    table = out.with_suffix(".md").read_text()
    assert f"| flat | LG-F/ID | {int(r['passed'])}/1 |" in table


def test_one_short_sweep_run_reports_what_happened(tmp_path):
    # Cut at 4 s of simulated time: the robot has only stood up, so the run honestly fails.
    out = tmp_path / "sweep.json"
    assert sweep.main(["--memq", "--sweep", "gap", "--values", "0.12", "--controllers", "HG-PD",
                       "--seeds", "0", "--max-sim-s", "4", "--out", str(out)]) == 0
    data = json.loads(out.read_text())
    (r,) = data["runs"]
    assert "error" not in r, r["error"]
    assert r["value"] == 0.12 and r["goal"][0] == pytest.approx(0.35 + 0.12 + GOAL_PAST_M)
    assert r["passed"] is False and r["sim_time_s"] <= 4.0 + 1e-6
    (f,) = data["findings"]
    assert f["passes"] == "0.12: 0/1" and f["largest_passing"] is None


def test_two_reports_are_compared_seed_by_seed(tmp_path, capsys):
    def runs(passes: dict) -> list[dict]:
        return [dict(row(), scenario=s, controller="LG-F/ID", seed=seed, passed=ok)
                for (s, seed), ok in passes.items()]

    old = runs({("blocks", 0): True, ("blocks", 1): False, ("blocks", 2): False, ("blocks", 3): True,
                ("logs", 0): True, ("logs", 9): True})
    new = runs({("blocks", 0): True, ("blocks", 1): True, ("blocks", 2): True, ("blocks", 3): False,
                ("logs", 0): False, ("logs", 7): True})  # logs seeds 9 and 7: in one report only
    blocks, logs, every = report.compare(old, new)
    assert (blocks["seeds"], blocks["passes_old"], blocks["passes_new"], blocks["won"], blocks["lost"]) == (
        4, 2, 3, 2, 1)
    assert blocks["p"] == 1.0  # 2 (1 + 3) / 8, capped
    assert (logs["seeds"], logs["won"], logs["lost"], logs["p"]) == (1, 0, 1, 1.0)
    assert (every["scenario"], every["seeds"], every["won"], every["lost"]) == ("all", 5, 2, 2)
    paths = [tmp_path / "old.json", tmp_path / "new.json"]
    for path, rows in zip(paths, (old, new), strict=True):
        path.write_text(json.dumps(rows))
    assert report.main(["--compare", *map(str, paths)]) == 0
    assert "| blocks | LG-F/ID | 4 | 2 | 3 | 2 | 1 | 1.0 |" in capsys.readouterr().out
