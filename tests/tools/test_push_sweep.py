"""tools/push_sweep.py: the runs it makes, the survival verdict and the tables on synthetic rows,
and the tool end to end on four real runs that every controller falls from."""

from __future__ import annotations

import json

import pytest

from lddaemon.core import config
from sim_robot.sim_config import SimConfig

from .tool_module import load_tool

push_sweep = load_tool("push_sweep")


def row(controller="HG-PD", state="standing", direction="+y", impulse=1.0, seed=0, **kw) -> dict:
    summary = {"push_start_s": [2.3], "falls": 0, "sim_time_s": 7.6, "final_mode": "BALANCING",
               "final_faults": "", "walk_ended": True, "walk_time_s": 3.6}
    return {"controller": controller, "state": state, "direction": direction, "impulse_n_s": impulse,
            "seed": seed, **summary, **kw}


def test_runs_cover_the_grid_and_their_pushes_load():
    runs = push_sweep.make_runs(push_sweep.CONTROLLERS, (1.0, 2.0), range(2))
    assert len(runs) == 3 * 2 * 2 * 2 * 2 and len({r.key for r in runs}) == len(runs)
    for r in runs[:4]:  # the standing and walking pushes, both directions
        cfg = config.load(SimConfig, "sim", r.walk["sim_overrides"])  # valid config/sim.yaml overrides
        (p,) = cfg.pushes
        assert p.duration == push_sweep.DURATION_S
        assert p.trigger == ("time" if r.tags["state"] == "standing" else "distance")
        assert p.impulse_W == tuple(1.0 * u for u in push_sweep.DIRECTIONS[r.tags["direction"]])


def test_the_default_and_quick_sweeps():
    impulses, seeds = push_sweep.grid(quick=False)
    assert len(push_sweep.make_runs(push_sweep.CONTROLLERS, impulses, seeds)) == 252  # docs/pushes.md
    impulses, seeds = push_sweep.grid(quick=True)
    assert impulses == push_sweep.QUICK_IMPULSES_N_S and list(seeds) == [0]
    assert len(push_sweep.make_runs(push_sweep.CONTROLLERS, impulses, seeds)) == 36
    assert push_sweep.grid(quick=True, impulses=[8.0], seeds=2) == ((8.0,), range(2))


def test_survival_needs_the_push_no_fall_time_after_it_and_the_daemon_in_control():
    assert push_sweep.survival(row()) == (True, "went on 5.3 s after the push, ended BALANCING")
    ok, why = push_sweep.survival(row(falls=1, sim_time_s=2.55, final_mode="SAFE", final_faults="FALL"))
    assert not ok and why == "fell 0.25 s after the push (the daemon latched FALL)"
    ok, why = push_sweep.survival(row(falls=1, sim_time_s=5.0, final_mode="WALKING"))
    assert not ok and "the daemon, in WALKING, had not latched FALL" in why
    assert not push_sweep.survival(row(push_start_s=[None], sim_time_s=2.0))[0]
    assert "under 2 s" in push_sweep.survival(row(sim_time_s=3.5))[1]  # ended too soon to tell
    assert "SAFE" in push_sweep.survival(row(final_mode="SAFE"))[1]
    assert not push_sweep.survival({"error": "boom"})[0]


def test_largest_survived_is_the_top_of_the_unbroken_run_of_the_grid():
    f = push_sweep.largest_survived
    assert f({1.0: [True, True], 2.0: [True, False], 3.0: [False]}) == (1.0, 1.0)
    assert f({1.0: [True], 2.0: [False], 3.0: [True]}) == (1.0, 3.0)  # 3.0 above a failure
    assert f({1.0: [False], 2.0: [True]}) == (None, 2.0)
    assert f({1.0: [False]}) == (None, None)


def test_the_tables(tmp_path):
    rows = [push_sweep.judged(r) for r in (
        row(impulse=1.0), row(impulse=2.0), row(impulse=2.0, seed=1),
        row(impulse=3.0, falls=1, sim_time_s=2.5, final_mode="SAFE", final_faults="FALL"),
        row(state="walking", direction="+x", impulse=1.0, push_start_s=[4.7], sim_time_s=8.7),
        row(state="walking", direction="+x", impulse=2.0, push_start_s=[4.7], sim_time_s=8.7),
        row(state="walking", direction="+x", impulse=3.0, push_start_s=[4.7], sim_time_s=8.7))]
    text = push_sweep.write_report(rows, [{"session": {"commit": "abc", "argv": ["tools/push_sweep.py"]}}],
                                   tmp_path / "p.md", ("HG-PD",), tmp_path / "doc.md")
    assert "| HG-PD | - | 2.0 (0.73 m/s) | >= 3.0 | - |" in text.splitlines()  # 2.0 N s / 2.75 kg
    assert "| HG-PD | standing | +y | 1/1 | 2/2 | 0/1 |" in text
    assert "- HG-PD standing +y, 3.0 N s: seed 0: fell 0.20 s after the push" in text
    assert "walk started 3.00-3.00 s" in text and "at commit abc:" in text
    assert (tmp_path / "p.md").read_text() == text
    assert (tmp_path / "doc.md").read_text().startswith(text) and "## How it was measured" in (
        tmp_path / "doc.md").read_text()


@pytest.mark.slow  # four lockstep runs: 5-16 s here
def test_the_tool_end_to_end_on_pushes_nobody_survives(tmp_path):
    out = tmp_path / "ps.json"
    assert push_sweep.main(["--controllers", "HG-PD", "--impulses", "8", "--seeds", "1", "--jobs", "2",
                            "--progress", "none", "--out", str(out)]) == 0
    rows = json.loads(out.read_text())
    assert len(rows) == 4 and not any(r["survived"] for r in rows)
    assert all(r["reason"].startswith("fell") for r in rows), [r["reason"] for r in rows]
    assert "| HG-PD | < 8.0 | < 8.0 | < 8.0 | < 8.0 |" in out.with_suffix(".md").read_text()
    assert push_sweep.main(["--report", "--out", str(out), "--controllers", "HG-PD"]) == 0
