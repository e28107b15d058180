"""The observe step against what the robot link does: reordered states, the robot's own
fault flags, a foreign command (docs/faults.md, bugs 5, 6 and 8).

A daemon alone over memq:// (tests/daemon/conftest.py) is fed robot states by hand.
"""

from __future__ import annotations

from ldlcm import robot_state_t

from lddaemon.core import protocol
from lddaemon.daemon.health import REORDER_WINDOW_S
from lddaemon.daemon.supervisor import SAFE_FAULTS, Fault


def test_a_state_overtaken_on_the_link_is_dropped_a_restarted_robot_is_not(alone):
    """Newest by robot time wins, not newest received (docs/faults.md, bug 8): with link
    jitter a state can arrive after a newer one; the estimator would see time go back."""
    health = alone.daemon.health

    def deliver(seq: int, utime_us: int) -> None:
        alone.status_after(protocol.new_state(seq=seq, utime=utime_us))

    deliver(10, 100_000)
    deliver(9, 90_000)  # 10 ms older: reordered by the link
    assert health.last_state.seq == 10 and health.reordered_states == 1
    deliver(11, 110_000)
    assert health.last_state.seq == 11
    deliver(0, 110_000 - round(2 * REORDER_WINDOW_S * 1e6))  # the robot restarted: its clock too
    assert health.last_state.seq == 0 and health.reordered_states == 1


def test_the_robots_own_fault_flags_become_daemon_faults(alone):
    """UNDERVOLTAGE, KILLSWITCH and COMMAND_REFUSED in robot_state_t.status show in
    daemon_status_t (docs/faults.md, bug 5); the kill switch (motor power cut) is SAFE."""
    assert Fault.ROBOT_KILLSWITCH in SAFE_FAULTS and Fault.ROBOT_UNDERVOLTAGE not in SAFE_FAULTS
    flags = (robot_state_t.UNDERVOLTAGE, robot_state_t.KILLSWITCH, robot_state_t.COMMAND_REFUSED)
    faults = (Fault.ROBOT_UNDERVOLTAGE, Fault.ROBOT_KILLSWITCH, Fault.ROBOT_REFUSED)
    for k, (flag, fault) in enumerate(zip(flags, faults, strict=True)):
        st = protocol.new_state(seq=k, utime=10_000 * (k + 1))
        st.status |= flag
        got = alone.status_after(st)
        assert got.faults & fault and fault.name in got.fault_names
        assert got.faults & ~fault & (Fault.ROBOT_UNDERVOLTAGE | Fault.ROBOT_KILLSWITCH
                                      | Fault.ROBOT_REFUSED) == 0


def test_a_command_this_daemon_did_not_send_is_a_fault(alone):
    """docs/faults.md, bug 6: the robot applying a seq beyond the daemon's own (another
    host, or an old daemon instance) shows as FOREIGN_COMMAND."""
    for k, applied in enumerate((-1, 1, 10**9)):  # none yet, ours, a foreign one
        st = protocol.new_state(seq=k, utime=10_000 * (k + 1))
        st.command_seq = applied
        assert bool(alone.status_after(st).faults & Fault.FOREIGN_COMMAND) == (applied == 10**9)


def test_a_resent_map_is_kept_a_changed_one_replaces_it(alone):
    """The simulator resends its static height map every second: the same grid keeps the
    map made from it (its normals are computed once, issue 16); another grid replaces it."""
    import numpy as np

    from lddaemon.core import transport
    from sim_robot.protocol import heightmap_msg

    health, heights = alone.daemon.health, np.zeros((20, 30))

    def deliver(k: int, h: np.ndarray):
        alone.tp.publish(transport.CH_HEIGHTMAP, heightmap_msg(-0.5, -0.5, 0.05, h, k, k))
        alone.status_after(protocol.new_state(seq=k, utime=10_000 * (k + 1)))
        return health.heightmap

    first = deliver(0, heights)
    assert first is not None and deliver(1, heights) is first  # resent: kept
    heights[3, 4] = 0.02
    changed = deliver(2, heights)
    assert changed is not first and changed.heights[4, 3] == np.float32(0.02)
