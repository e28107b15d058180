"""tools/model_error_sweep.py: the grid (level 0 the true model), the pass test, the report."""

from __future__ import annotations

import json

import pytest

from .test_table1 import _record
from .tool_module import load_tool

sweep = load_tool("model_error_sweep")


def test_levels_become_model_error_bounds_and_level_0_is_the_true_model():
    runs = sweep.make_runs(["HG-PD", "LG-F/ID"], [0.0, 0.2], range(2), com_m=0.004, drive=0.3)
    assert len(runs) == 8 and len({r.key for r in runs}) == 8
    assert "model_error" not in runs[0].kwargs()
    assert runs[2].kwargs()["model_error"] == {"mass": 0.2, "com_m": 0.004, "drive": 0.3}
    assert [r.seed for r in runs] == [0] * 4 + [1] * 4


def test_pass_needs_no_fall_an_ended_walk_and_the_course():
    ok = {"falls": 0, "walk_ended": True, "distance_m": 0.75}
    assert sweep.judge(ok, 0.8)[0]
    assert not sweep.judge({**ok, "falls": 1}, 0.8)[0]
    assert not sweep.judge({**ok, "walk_ended": False}, 0.8)[0]
    assert not sweep.judge({**ok, "distance_m": 0.5}, 0.8)[0]


def test_the_report_from_the_log(tmp_path):
    runs = sweep.make_runs(["LG-F/ID"], [0.0, 0.3], range(1))
    good = {"falls": 0, "walk_ended": True, "distance_m": 0.79, "foothold_error_mm": 8.0,
            "foothold_error_trunk_mm": 5.0, "failure": {"cause": "none"}}
    fell = {"falls": 1, "walk_ended": False, "distance_m": 0.3, "foothold_error_mm": 50.0,
            "failure": {"cause": "fell, no feature touched"}}
    log = tmp_path / "m.jsonl"
    log.write_text("".join(json.dumps(x) + "\n" for x in [
        {"session": {"commit": "abc", "scenario": "flat", "distance_m": 0.8, "com_mm": 3.0, "drive": 0.5}},
        _record(runs[0], good), _record(runs[1], fell)]))
    out = tmp_path / "m.json"
    assert sweep.main(["--report", "--out", str(out), "--controllers", "LG-F/ID",
                       "--levels", "0", "0.3"]) == 0
    md = out.with_suffix(".md").read_text()
    assert "| LG-F/ID | 1/1 | 0/1 |" in md
    assert "| LG-F/ID | 8.0 | - |" in md  # a fallen run's foothold error is not averaged
    assert "| LG-F/ID | - | fell, no feature touched 1 |" in md


@pytest.mark.slow
def test_one_real_walk_on_a_wrong_model(tmp_path):
    out = tmp_path / "m.json"
    assert sweep.main(["--controllers", "LG-F/ID", "--levels", "0.2", "--repeats", "1", "--distance", "0.4",
                       "--jobs", "1", "--progress", "none", "--out", str(out)]) == 0
    (row,) = json.loads(out.read_text())
    assert row["walk"]["model_error"] == {"mass": 0.2, "com_m": 0.003, "drive": 0.5}
    assert row["passed"] == sweep.judge(row, 0.4)[0]
    assert row["foothold_error_mm"] is not None  # it stood up and stepped
