"""tools/kf_sweep.py: the grid (Table I runs once per k_F) and its report from a campaign log."""

from __future__ import annotations

import json

import pytest

from .test_table1 import _record, summary
from .tool_module import load_tool

kf_sweep = load_tool("kf_sweep")


def test_each_table1_run_once_per_gain_with_the_gain_in_the_walk():
    runs = kf_sweep.make_runs(["LG-F/ID"], [4.0, 5.0], [0.0, 0.2], range(2))
    assert len(runs) == 2 * 2 * 2 and len({r.key for r in runs}) == len(runs)
    assert [r.seed for r in runs] == [0] * 4 + [1] * 4
    assert [(r.tags["height_cm"], r.tags["k_F"]) for r in runs[:4]] == [(4.0, 0.0), (4.0, 0.2),
                                                                        (5.0, 0.0), (5.0, 0.2)]
    assert runs[1].kwargs()["controller_overrides"] == {"k_F": 0.2}
    assert runs[1].scenario_overrides == {"features.obstacle.height": 0.04}


def test_the_report_counts_passes_and_averages_the_peaks(tmp_path):
    runs = kf_sweep.make_runs(["LG-F/ID"], [5.0], [0.0, 0.2], range(2))
    impact = {"t_s": 5.7, "part": "foot", "leg": "FL", "where": "face"}
    passed = summary(impact={**impact, "peak_force_N": 10.0, "peak_pitch_rate_deg_s": 20.0})
    fell = summary(falls=1, trunk=0.3, feet=(0.35, 0.3, 0.1, 0.1), failure={"cause": "tripped"},
                   impact={**impact, "peak_force_N": 30.0, "peak_pitch_rate_deg_s": 90.0})
    log = tmp_path / "k.jsonl"
    lines = [{"session": {"commit": "abc"}}, _record(runs[0], passed), _record(runs[1], fell),
             _record(runs[2], fell), _record(runs[3], fell)]
    log.write_text("".join(json.dumps(x) + "\n" for x in lines))
    out = tmp_path / "k.json"
    assert kf_sweep.main(["--report", "--out", str(out), "--controllers", "LG-F/ID", "--heights", "5",
                          "--k-F", "0", "0.2"]) == 0
    md = out.with_suffix(".md").read_text()
    assert "| LG-F/ID | 5 | 1/2 | 0/2 |" in md  # passes
    assert "| LG-F/ID | 5 | 20.0 | 30.0 |" in md  # mean peak force [N]
    assert "| LG-F/ID | 5 | 55.0 | 90.0 |" in md  # mean peak pitch rate [deg/s]
    assert "| LG-F/ID | 5 | tripped 1 | tripped 2 |" in md
    assert (tmp_path / "k_pass_rate.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


@pytest.mark.slow
def test_one_real_run_has_its_gain_and_the_impact(tmp_path):
    out = tmp_path / "k.json"
    assert kf_sweep.main(["--controllers", "LG-F/ID", "--heights", "5", "--k-F", "0.2", "--repeats", "1",
                          "--jobs", "1", "--progress", "none", "--no-plots", "--out", str(out)]) == 0
    (row,) = json.loads(out.read_text())
    assert row["walk"]["controller_overrides"] == {"k_F": 0.2} and row["k_F"] == 0.2
    # A 5 cm unperceived board is met by some part of the robot before the run ends.
    impact = row["impact"]
    assert impact is not None and impact["peak_force_N"] > 0.0
    assert impact["part"] in ("foot", "shank", "trunk")
    assert "| LG-F/ID | 5 |" in out.with_suffix(".md").read_text()
