"""The soak (issue 17 item 8): its 60 s form, two real processes in real time over udpm,
the RSS measurement it rests on and its goal sequencing (against a stand-in monitor).

The 60 s form asserts what must hold on any machine (no fall, both processes alive, a
goal reached, the RSS sampled, the summary complete and its verdict the one its
measurements give), not zero deadline misses: on a loaded machine those measure the load.
"""

from __future__ import annotations

import json
import math
import os
import subprocess

import ldlcm
import pytest
from ldlcm import daemon_status_t as S

from lddaemon.core import transport
from lddaemon.core.robot import REPO_ROOT
from lddaemon.harness import soak

SOAK_S = 60.0  # [s] the suite's form
WARMUP_S = 20.0  # [s] shorter than the default 60 s, so that the RSS has a series to fit
SAMPLE_S = 2.0  # [s]


def test_rss_of_this_process_matches_statm():
    """VmRSS (kB) against the resident pages of /proc/self/statm, read right after."""
    rss = soak.rss_mib(os.getpid())
    with open("/proc/self/statm") as f:
        statm = int(f.read().split()[1]) * os.sysconf("SC_PAGE_SIZE") / 2**20
    assert rss is not None and abs(rss - statm) < 1.0  # [MiB] what two reads a moment apart may differ


def test_rss_growth_is_the_slope_after_the_warmup_of_the_last_pid():
    def row(t, rss, planner_pid):
        return {"t_s": t, "pid": {"sim": 1, "planner": planner_pid}, "rss_mib": {"sim": rss, "planner": rss}}

    # 100 MiB + 1 MiB per minute after the warm-up; a spike before it is not counted.
    samples = [row(0.0, 500.0, 7)] + [row(t, 100.0 + t / 60.0, 7 if t < 300 else 8)
                                      for t in range(60, 601, 30)]
    g = soak.rss_growth(samples, "sim", warmup_s=60.0)
    assert g["growth_mib_per_h"] == pytest.approx(60.0)
    assert (g["start_mib"], g["end_mib"], g["growth_mib"]) == (101.0, 110.0, 9.0)
    p = soak.rss_growth(samples, "planner", warmup_s=60.0)
    assert p["pids"] == 2 and p["start_mib"] == 105.0  # the restarted planner's series only
    assert soak.rss_growth(samples[:2], "sim", warmup_s=60.0)["growth_mib_per_h"] is None


@pytest.mark.slow
def test_a_60_s_soak_walks_without_falling_and_reports_everything(tmp_path, udpm_url, capsys):
    out = tmp_path / "soak"
    rc = soak.main(["--duration", str(SOAK_S), "--warmup", str(WARMUP_S), "--sample", str(SAMPLE_S),
                    "--url", udpm_url, "--out", str(out)])
    text = capsys.readouterr().out
    result = json.loads((out / "soak.json").read_text())
    s = result["summary"]
    assert s["falls"] == 0, text
    assert s["processes_alive"] and s["processes_clean_exit"], text
    assert s["goals_reached"] >= 1 and result["legs"][0]["result"] == "reached", text
    assert s["distance_m"] > 0.5  # [m] the first goal is 1 m ahead
    # The verdict is the measurements': exit code, ok and the failures agree.
    assert s["ok"] == (not s["failures"]) and rc == (0 if s["ok"] else 1)
    # RSS sampled for both processes (and the daemon's planner) after the warm-up.
    for name in ("sim", "daemon", "planner"):
        g = s["rss"][name]
        assert g["samples"] >= 2, (name, g)
        assert 10.0 < g["start_mib"] < 4096.0 and 10.0 < g["end_mib"] < 4096.0, (name, g)
        assert g["growth_mib_per_h"] is not None
    # The daemon ran at 100 Hz for most of the minute (its tick counts skipped ticks too).
    assert s["ticks"] > 0.5 * 100 * SOAK_S
    assert 0 <= s["deadline_misses"] <= s["ticks"] and s["deadline_misses_per_h"] is not None
    assert s["compute_max_ms"] > 0.0 and s["compute_max_ms"] >= s["compute_p99_ms_end"] > 0.0
    assert s["watchdog_freezes"] >= 0 and isinstance(s["fault_edges"], dict)
    assert len(result["samples"]) >= 0.5 * SOAK_S / SAMPLE_S
    assert result["samples"][-1]["sim_t_s"] > 0.5 * SOAK_S  # the simulator ran in real time
    assert "WALKING" in [m[1] for m in result["mode_changes"]]
    assert "soak: falls: 0" in text and "soak: RSS daemon:" in text


def test_make_soak_passes_soak_args():
    """`make soak SOAK_ARGS=...` (README, docs/faults.md) runs the soak in the namespace
    with them (dry run: nothing runs)."""
    r = subprocess.run(["make", "-n", "-C", str(REPO_ROOT), "soak", "SOAK_ARGS=--duration 300"],
                       capture_output=True, text=True, timeout=60)
    assert r.returncode == 0, r.stderr
    assert "tools/netns .venv/bin/python -m lddaemon.harness.soak --duration 300" in r.stdout


class _Monitor:
    """What GoalCycle reads of a WalkMonitor: the last status and truth, the truth clock."""

    def __init__(self):
        self.t, self.goal = 0.0, None
        self.truth = ldlcm.sim_truth_t()
        self.truth.qpos = [0.0, 0.0, 0.12, 1.0, 0.0, 0.0, 0.0] + [0.0] * 12
        self.status = ldlcm.daemon_status_t()
        self.set(S.BALANCING, S.GOAL_NONE, (0.0, 0.0, 0.0))

    def set(self, mode, goal_state, goal):
        self.status.mode, self.status.goal_state, self.status.goal = mode, goal_state, list(goal)

    def truth_yaw(self) -> float:
        return 0.0


def test_goals_alternate_an_old_end_is_not_the_new_goals_and_a_timed_out_goal_is_followed_at_once():
    with transport.Transport("memq://") as tp:
        sent = []
        tp.subscribe(transport.CH_OPERATOR, ldlcm.operator_command_t, on_message=sent.append)
        m = _Monitor()
        goals = soak.GoalCycle(tp, m, distance_m=1.0, speed_mps=0.08, log=lambda text: None)

        def advance(t):
            m.t = t
            goals.poll()
            tp.drain(0.0)

        advance(0.5)
        advance(1.6)  # balanced for more than BALANCE_S: the first goal goes out
        assert [list(c.pose) for c in sent] == [[1.0, 0.0, 0.0]]
        m.set(S.WALKING, S.GOAL_ACTIVE, (1.0, 0.0, 0.0))
        advance(5.0)
        m.set(S.BALANCING, S.GOAL_REACHED, (1.0, 0.0, 0.0))
        advance(20.0)
        assert goals.legs[0].result == "reached"
        advance(20.5)
        advance(21.6)  # balanced for BALANCE_S again: the second goal, back at the start facing backward
        assert len(sent) == 2 and sent[-1].pose[2] == pytest.approx(math.pi)
        advance(22.0)  # the status still shows the first goal's end: not the second's
        assert goals.legs[1].result == "running"
        m.set(S.WALKING, S.GOAL_ACTIVE, (0.0, 0.0, -math.pi))  # the daemon wraps the yaw
        bound = goals.legs[1].bound_s
        advance(21.6 + bound + 0.1)  # still walking past its bound
        assert goals.legs[1].result == "timed out"
        assert len(sent) == 3 and list(sent[-1].pose) == [1.0, 0.0, 0.0]
        assert sent[0].seq < sent[1].seq < sent[2].seq  # the daemon's operator rule: numbers advance
        assert goals.legs[2].t_sent == m.t  # sent at once, whatever the mode
        assert goals.counts() == {"goals_sent": 3, "goals_reached": 1, "goals_abandoned": 0,
                                  "goals_timed_out": 1, "distance_m": 0.0}
