"""The rerun recording: a short real run written to .rrd and read back with rerun's reader."""

from __future__ import annotations

from rerun.chunk import RrdReader

from lddaemon import robot, transport
from lddaemon.daemon import app
from lddaemon.telemetry import TelemetryRecorder
from sim_robot.main import lockstep_pair

SIM_S = 1.5  # [s] of simulated time: 150 states


def test_recording_holds_the_frame_tree_and_the_joint_channels(tmp_path):
    tp = transport.Transport("memq://")
    rrd = tmp_path / "run.rrd"
    recorder = TelemetryRecorder(tp, rrd, flush_s=0.5)
    periods = 0
    for _ in lockstep_pair(tp, app.load_configs(), scenario="flat", duration_s=SIM_S):
        recorder.poll(0.0)
        periods += 1
    recorder.close()
    chunks = RrdReader(rrd).stream().to_chunks()
    rows: dict[str, int] = {}
    for chunk in chunks:
        rows[str(chunk.entity_path)] = rows.get(str(chunk.entity_path), 0) + chunk.num_rows
    for leg in robot.LEGS:
        for joint in robot.JOINTS:
            for name in ("q", "q_d", "tau", "ff"):
                # One row per robot state (a few may still be in flight at the end).
                assert rows.get(f"/joints/{leg}/{joint}/{name}", 0) >= periods - 5, (leg, joint, name)
    for path in ("/world/truth/trunk", "/world/truth/feet", "/world/trunk", "/daemon/compute_ms",
                 "/feet/FL/force_z"):
        assert rows.get(path, 0) > 0, path
