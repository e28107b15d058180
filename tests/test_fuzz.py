"""Live fuzz, short form (the long form: tools/fuzz.py, docs/faults.md "Fuzzing").

The real daemon and simulator over udpm; while the robot stands and while it walks, every
channel either reads (LD_STATE, LD_MOCAP, LD_HEIGHTMAP, LD_OPERATOR, LD_COMMAND) gets
PACKETS broken packets made from the real traffic (lddaemon.harness.fuzz.KINDS). Neither
process dies or stalls, the robot does not fall, no false FALL, every command the daemon
sends stays within the robot's limits, the receivers count the broken packets by reason,
and the replayed commands are dropped by the robot.
"""

from __future__ import annotations

from lddaemon.core import config as configlib
from lddaemon.core import transport
from lddaemon.core.robot import RobotConfig
from lddaemon.harness.fuzz import CHANNEL_TYPES, KINDS, fuzz_rig

PACKETS = 1000  # per channel and phase: ~1 s each at RATE_HZ
RATE_HZ = 1000.0
# Of the packets sent, at least this share is dropped and counted by the receiver's
# transport: all but the replays (1 kind in len(KINDS), judged after decoding) and what
# the kernel's socket buffer may lose under the burst.
COUNTED_FRACTION = 0.7 * (1 - 1 / len(KINDS))
# The loop's rate during a fuzz against its rate just before: a fuzz that stalled the drain
# would stop it; the loaded 2-core machine alone moves it by ~20% (and a 0.3 s window by
# far more: the mean over the fuzz, not its slowest second as tools/fuzz.py judges).
RATE_FRACTION = 0.5
MAX_GAP_MS = 1000.0  # [ms] between two of the daemon's ticks: no stall, generous for the loaded machine
DAEMON_CHANNELS = (transport.CH_STATE, transport.CH_MOCAP, transport.CH_HEIGHTMAP, transport.CH_OPERATOR)


def test_fuzz_every_input_channel_standing_and_walking(udpm_url, tmp_path):
    tau_limit = configlib.load(RobotConfig, "robot").per_joint("torque_limit")
    rows = fuzz_rig(udpm_url, tmp_path, list(CHANNEL_TYPES), ["standing", "walking"], PACKETS, RATE_HZ,
                    seed=0, tau_limit=tau_limit)
    assert len(rows) == 2 * len(CHANNEL_TYPES)
    for r in rows:
        what = f"{r['channel']} {r['phase']}"
        assert r["daemon_alive"] and r["sim_alive"], what
        assert not r["fell"] and "FALL" not in r["faults_seen"], (what, r["faults_seen"])
        assert r["commands_checked"] > 0, what
        assert r["commands_out_of_limits"] == 0, (what, r["out_of_limits_example"])
        assert r["max_tick_period_ms"] < MAX_GAP_MS, what
        assert r["tick_rate_hz"] >= RATE_FRACTION * r["tick_rate_before_hz"], (what, r)
        if r["phase"] == "walking":
            assert "WALKING" in r["modes"], what
    last = rows[-1]
    assert last["daemon_exit_code"] == 0 and last["robot_exit_code"] == 0
    sent = {ch: sum(r["packets"] for r in rows if r["channel"] == ch) for ch in CHANNEL_TYPES}
    for ch in DAEMON_CHANNELS:
        counted = last["daemon_dropped_by_reason"].get(ch, {})
        assert set(counted) <= set(transport.REASONS), counted
        assert sum(counted.values()) >= COUNTED_FRACTION * sent[ch], (ch, counted, sent[ch])
    counted = last["robot_dropped_by_reason"].get(transport.CH_COMMAND, {})
    assert set(counted) <= set(transport.REASONS), counted
    assert sum(counted.values()) >= COUNTED_FRACTION * sent[transport.CH_COMMAND], counted
    # exact replays pass the transport: the robot drops them as old commands
    assert sum(r["late_commands"] for r in rows if r["channel"] == transport.CH_COMMAND) > 0
