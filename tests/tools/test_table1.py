"""tools/table1.py: the pass criterion, the table, the report and plots from a campaign log on
synthetic summaries, WalkMonitor's end position fields, and one short real run over udpm whose
row must carry what the table needs."""

from __future__ import annotations

import json

import ldlcm
import pytest

from lddaemon.control.controllers import CONTROLLER_NAMES
from lddaemon.core import robot
from lddaemon.harness.experiment import WalkMonitor

from .tool_module import load_tool

table1 = load_tool("table1")

END = table1.BOARD_END_X  # 0.40: the board spans x = 0.30 .. 0.40 m


def summary(falls=0, trunk=0.8, feet=(0.9, 0.9, 0.7, 0.7), **kw) -> dict:
    return {"falls": falls, "final_trunk_x_m": trunk, "final_feet_x_m": list(feet), **kw}


def run(controller, height, outcome, seed=0, **kw) -> dict:
    return {"controller": controller, "height_cm": height, "seed": seed, "outcome": outcome, **kw}


def test_the_board_is_the_scenario_files_and_the_readmes():
    # Read from config/scenarios/box_3cm.yaml, not copied; docs/results.md quotes 0.30-0.40 m.
    assert (table1.BOARD_START_X, table1.BOARD_END_X) == pytest.approx((0.30, 0.40))
    assert (table1.BOARD_RIGHT_Y, table1.BOARD_LEFT_Y) == pytest.approx((-0.5, 0.5))
    assert "board at x = 0.30-0.40 m" in (robot.REPO_ROOT / "docs" / "results.md").read_text()
    assert table1.FOOT_RADIUS is robot.FOOT_RADIUS and table1.CONTROLLERS == CONTROLLER_NAMES


def test_pass_needs_no_fall_and_everything_beyond_the_board():
    assert table1.judge(summary())[0] == "P"
    # A fall on the board is F, whatever the positions.
    assert table1.judge(summary(falls=1))[0] == "F"
    assert table1.judge(summary(falls=1, trunk=0.2, feet=(0.29, 0.28, 0.08, 0.08)))[0] == "F"
    # A fall with every foot well short of the board: never reached it (the paper's X).
    assert table1.judge(summary(falls=1, trunk=-0.1, feet=(0.04, 0.04, -0.08, -0.04)))[0] == "X"
    # No fall, but a hind foot still on (or touching) the board: not passed (S: stopped short).
    assert table1.judge(summary(feet=(0.6, 0.6, END + 0.005, 0.6)))[0] == "S"
    assert table1.judge(summary(feet=(0.6, 0.6, END + table1.FOOT_RADIUS + 0.001, 0.6)))[0] == "P"
    # No fall, stopped in front of the board (the daemon aborted the walk).
    assert table1.judge(summary(trunk=0.25, feet=(0.29, 0.29, 0.1, 0.1)))[0] == "S"
    # Beyond the board in x, but round its end (session 16: LG-ID 7 cm seed 8 of panel b)
    # ended at y = 0.81 m): not a crossing; across it, however oblique, is.
    assert table1.judge(summary(final_trunk_y_m=0.81))[0] == "S"
    assert "round the board's end" in table1.judge(summary(final_trunk_y_m=-0.6))[1]
    assert table1.judge(summary(final_trunk_y_m=0.3))[0] == "P"
    # No result at all.
    assert table1.judge({"error": "boom"})[0] == "F"
    assert table1.judge(summary(trunk=None))[0] == "F"


def test_cell_text():
    assert table1.cell_text(["P"] * 10) == "P"
    assert table1.cell_text(["F"] * 3) == "F"
    assert table1.cell_text(["X"] * 3) == "X"
    assert table1.cell_text(["S"] * 3) == "S"
    assert table1.cell_text(["X", "F"]) == "F"
    assert table1.cell_text(["S", "F"]) == "F"
    assert table1.cell_text(["P"] * 7 + ["F"] * 3) == "7/10"
    assert table1.cell_text([]) == ""


def test_markdown_table_has_the_papers_shape():
    runs = []
    for seed in range(2):
        runs += [run("HG-PD", 1.0, "P", seed, foothold_error_trunk_mm=10.0, foothold_error_mm=50.0),
                 run("HG-PD", 4.0, "F", seed),
                 run("LG-PD", 1.0, "X", seed),
                 run("LG-F/ID", 4.0, "P" if seed else "F", seed),
                 run("MG-ID", 4.0, "S", seed),
                 run("HG-PD", "flat", "P", seed, falls=0, foothold_error_trunk_mm=8.0 + seed,
                     foothold_error_mm=40.0),
                 run("LG-PD", "flat", "F", seed, falls=1)]
    runs.append(run("HG-F", 1.0, "F", error="crashed"))  # errors are not counted
    md = table1.format_markdown(runs, heights=(1.0, 4.0))
    lines = md.splitlines()
    header = next(line for line in lines if line.startswith("| obstacle"))
    assert header.split("|")[2:-1] == [f" {c} " for c in table1.CONTROLLERS]
    row = {line.split("|")[1].strip(): [c.strip() for c in line.split("|")[2:-1]]
           for line in lines if line.startswith("| ")}
    col = {c: i for i, c in enumerate(table1.CONTROLLERS)}
    # The measured table comes first; dict() keeps the last row of a label, so read in order.
    measured = [line for line in lines if line.startswith("| 1.0 ") or line.startswith("| 4.0 ")]
    m1, m4 = ([c.strip() for c in m.split("|")[2:-1]] for m in measured[:2])
    assert m1[col["HG-PD"]] == "P" and m1[col["LG-PD"]] == "X" and m1[col["HG-F"]] == ""
    assert m4[col["HG-PD"]] == "F" and m4[col["LG-F/ID"]] == "1/2" and m4[col["MG-ID"]] == "S"
    assert row["flat: foothold error rel. trunk [mm]"][col["HG-PD"]] == "8.5"
    assert row["flat: foothold error rel. trunk [mm]"][col["LG-PD"]] == "fail"
    assert row["passed board runs: rel. trunk [mm]"][col["HG-PD"]] == "10.0"
    assert row["paper sim, avg. tracking [mm]"][col["LG-F/ID"]] == "6.3"
    assert row["paper sim, avg. tracking [mm]"][col["LG-PD"]] == "fail"
    # The paper's table follows, with its 6.5 cm row; then the agreement count.
    assert row["6.5"][col["LG-F/ID"]] == "P" and row["7.0"][col["LG-F/ID"]] == "F"
    assert "Agreement with the paper" in md and "LG-F/ID 4.0 cm: measured 1/2, paper P" in md
    assert "MG-ID 4.0 cm: measured S, paper P" in md and "HG-PD 4.0 cm" not in md.split("Cells that")[1]


def test_paper_transcription_is_complete():
    for h, cells in table1.PAPER_TABLE1A.items():
        assert len(cells) == 12, h
    assert len(table1.PAPER_TRACKING_MM) == 12


class _FakeTransport:
    def __init__(self):
        self.handlers = {}

    def subscribe(self, channel, _type, on_message):
        self.handlers[channel] = on_message


def test_walk_monitor_reports_where_the_robot_ended():
    tp = _FakeTransport()
    mon = WalkMonitor(tp)
    assert mon.summary("X")["final_feet_x_m"] is None
    truth = ldlcm.sim_truth_t()
    truth.utime = 2_000_000
    truth.qpos = [0.5, -0.25] + [0.0] * 17
    truth.p_WF = [[0.6, 0.1, 0.0], [0.61, -0.1, 0.0], [0.4, 0.1, 0.0], [0.41, -0.1, 0.0]]
    from lddaemon.core import transport
    tp.handlers[transport.CH_SIM_TRUTH](truth)
    s = mon.summary("X")
    assert s["final_trunk_x_m"] == 0.5 and s["final_trunk_y_m"] == -0.25
    assert s["final_feet_x_m"] == [0.6, 0.61, 0.4, 0.41]
    assert s["walk_ended"] is False and s["sim_time_s"] == 2.0


def test_the_runs_are_the_grid_seed_by_seed_with_the_board_height_overridden():
    runs = table1.make_runs(["HG-PD", "LG-F/ID"], [2.0, 4.0], range(2), course_m=0.8, speed_mps=0.08)
    assert len(runs) == 2 * 3 * 2 and len({r.key for r in runs}) == len(runs)
    assert [r.seed for r in runs] == [0] * 6 + [1] * 6  # whole repetitions first
    flat, board = runs[0], runs[2]
    assert (flat.scenario, flat.scenario_overrides, flat.tags) == ("flat", None, {"height_cm": "flat"})
    assert (board.scenario, board.scenario_overrides, board.tags) == (
        "box_3cm", {"features.obstacle.height": 0.02}, {"height_cm": 2.0})
    assert board.kwargs()["distance_m"] == 0.8 and board.kwargs()["stop_when_fallen"] is True


def test_panel_b_runs_carry_the_wrong_model_and_bad_bounds_are_refused(capsys):
    runs = table1.make_runs(["LG-F/ID"], table1.PANEL_B_HEIGHTS_CM, range(1), flat=False,
                            model_error=table1.TABLE1B_MODEL_ERROR)
    assert [r.tags["height_cm"] for r in runs] == [2.0, 4.0, 6.0, 7.0]
    assert all(r.kwargs()["model_error"] == table1.TABLE1B_MODEL_ERROR for r in runs)
    # The wrong model is part of what a run is: another bound, another run (and log key).
    other = table1.make_runs(["LG-F/ID"], [2.0], range(1), flat=False, model_error={"mass": 0.2})
    assert other[0].key != runs[0].key
    for bad in (["mass=2"], ["weight=0.1"], ["mass"]):
        with pytest.raises(SystemExit):
            table1.main(["--panel", "b", "--model-error", *bad, "--out", "/nonexistent/t.json"])
        assert "--model-error" in capsys.readouterr().err


def _record(run, summary=None, error=None, attempt=1):
    return {"key": run.key, "label": run.label, "run": run.spec(), "attempt": attempt, "summary": summary,
            "error": error, "wall_s": 5.0, "host": "h", "pid": 1}


def test_the_report_and_plots_come_from_the_campaign_log(tmp_path):
    runs = table1.make_runs(["HG-PD", "LG-PD"], [2.0], range(2), flat=False)
    passed = summary(foothold_error_trunk_mm=4.0, foothold_error_mm=9.0)
    fell_early = summary(falls=1, trunk=-0.1, feet=(0.04, 0.04, -0.08, -0.04))
    log = tmp_path / "t.jsonl"
    lines = [{"session": {"commit": "abc123", "distance_m": 0.8, "speed_mps": 0.08}},
             _record(runs[0], passed), _record(runs[1], fell_early),
             _record(runs[2], None, "crashed: killed by signal 11 (SIGSEGV)"),
             _record(runs[2], passed, attempt=2),
             _record(runs[3], None, "timed out after 600 s (killed)"),
             _record(runs[3], None, "timed out after 600 s (killed)", attempt=2),
             {"session_end": {"wall_s": 120.0}}]
    log.write_text("".join(json.dumps(x) + "\n" for x in lines))
    out = tmp_path / "t.json"
    assert table1.main(["--report", "--out", str(out), "--controllers", "HG-PD", "LG-PD",
                        "--heights", "2"]) == 0
    md = out.with_suffix(".md").read_text()
    assert "| 2.0 | P | X |" in md  # the timed-out LG-PD seed 1 has no result: not counted
    assert "runs retried after a crash or hang: 2; runs without a result after the retry: 1" in md
    assert "- LG-PD 2.0 cm seed 1: timed out after 600 s (killed)" in md
    rows = json.loads(out.read_text())
    assert [(r["controller"], r["seed"], r["outcome"]) for r in rows] == [
        ("HG-PD", 0, "P"), ("LG-PD", 0, "X"), ("HG-PD", 1, "P"), ("LG-PD", 1, "F")]
    for name in ("t_pass_rate.png", "t_heatmap.png"):
        assert (tmp_path / name).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


@pytest.mark.slow
def test_one_real_run_over_udpm_has_the_fields_the_table_needs(tmp_path, udpm_url):
    # One lockstep walk over udpm in the namespace, forked by the campaign (a few seconds).
    from urllib.parse import urlsplit

    (run,) = table1.make_runs(["HG-PD"], [1.0], [0], flat=False)
    res = table1.campaign.run_campaign([run], tmp_path / "t.jsonl", jobs=1, transport="udpm",
                                       port_base=urlsplit(udpm_url).port, progress="none")
    (row,) = table1.rows_of(res.records)
    assert "error" not in row, row.get("error")
    for key in ("controller", "height_cm", "seed", "falls", "distance_m", "final_trunk_x_m",
                "final_feet_x_m", "walk_ended", "foothold_error_mm", "foothold_error_trunk_mm",
                "wall_s", "outcome", "reason", "passed"):
        assert key in row, key
    assert len(row["final_feet_x_m"]) == robot.NUM_LEGS
    assert row["outcome"] in ("P", "F", "X") and row["reason"]


@pytest.mark.slow
def test_panel_b_end_to_end_a_real_run_on_the_wrong_model(tmp_path, capsys):
    """`make table1-b`'s path with one real lockstep run (memq): the run carries the bounds,
    the report says the model was wrong, and the run's summary has its failure and impact."""
    out = tmp_path / "b.json"
    assert table1.main(["--panel", "b", "--controllers", "LG-ID", "--heights", "4", "--repeats", "1",
                        "--no-flat", "--jobs", "1", "--progress", "none", "--no-plots",
                        "--out", str(out)]) == 0
    (row,) = json.loads(out.read_text())
    assert row["walk"]["model_error"] == table1.TABLE1B_MODEL_ERROR and row["height_cm"] == 4.0
    assert row["outcome"] in ("P", "F", "S", "X") and "failure" in row and "impact" in row
    assert "the daemon's model wrong" in out.with_suffix(".md").read_text()
