"""tools/record_run.py: a run of a campaign log made again with a rerun recording, the same run."""

from __future__ import annotations

import subprocess
import sys

import pytest
from rerun.chunk import RrdReader

from lddaemon.core import robot
from lddaemon.harness import campaign

TOOL = robot.REPO_ROOT / "tools" / "record_run.py"
TINY_SIM_S = 1.5  # [s] the start of a stand-up: a few wall seconds


@pytest.mark.slow
def test_a_logged_run_is_made_again_with_a_recording(tmp_path):
    run = campaign.Run("LG-F/ID", "flat", seed=1, walk={"distance_m": 0.2, "max_sim_s": TINY_SIM_S})
    log = tmp_path / "c.jsonl"
    res = campaign.run_campaign([run], log, jobs=1, progress="none")
    assert res.counts.errors == 0
    rrd = tmp_path / "run.rrd"
    for name in (run.key, run.label):
        r = subprocess.run([sys.executable, str(TOOL), str(log), name, "--out", str(rrd)],
                           capture_output=True, text=True, timeout=300)
        assert r.returncode == 0, r.stdout + r.stderr
        assert "equals the logged one" in r.stdout and '"cause"' in r.stdout
        assert rrd.stat().st_size > 10_000
    # A real recording, read back with rerun's reader: the robot's joints over the run.
    entities = {str(chunk.entity_path) for chunk in RrdReader(rrd).stream()}
    assert any(e.startswith("/joints") for e in entities), sorted(entities)[:20]
    r = subprocess.run([sys.executable, str(TOOL), str(log), "no such run"], capture_output=True, text=True,
                       timeout=60)
    assert r.returncode == 2 and "no run 'no such run'" in r.stderr
