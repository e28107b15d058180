"""The observe step against what the robot link does: reordered states, the robot's own
fault flags, a foreign command (docs/faults.md, bugs 5, 6 and 8).

A daemon alone over memq:// (tests/daemon/conftest.py) is fed robot states by hand.
"""

from __future__ import annotations

from ldlcm import robot_state_t

from lddaemon.core import protocol, transport
from lddaemon.daemon.health import RELOCK_STATES, TAKEOVER_QUIET_S
from lddaemon.daemon.supervisor import SAFE_FAULTS, Fault
from lddaemon.harness.rig import valid_message


def _state(seq: int, boot_id: int = 7, period_us: int = 10_000):
    """A state of robot ``boot_id``, one per period: utime = (seq + 1) periods."""
    st = protocol.new_state(seq=seq, utime=period_us * (seq + 1))
    st.boot_id = boot_id
    return st


def test_a_state_overtaken_on_the_link_or_replayed_is_dropped(alone):
    """Newest by robot time wins, not newest received (docs/faults.md, bug 8): with link
    jitter a state can arrive after a newer one; a replay (a recording played back) is an
    old state too. Both are dropped and counted, BAD_INPUT for that tick."""
    health = alone.daemon.health
    for seq in range(10, 13):
        alone.status_after(_state(seq))
    got = alone.status_after(_state(11))  # reordered by the link, or replayed
    assert health.last_state.seq == 12 and health.streams.state_guard.dropped[protocol.OLD] == 1
    assert got.faults & Fault.BAD_INPUT
    alone.status_after(_state(2))  # a replay from long ago
    assert health.last_state.seq == 12 and health.streams.state_guard.dropped[protocol.OLD] == 2
    assert not alone.status_after(_state(13)).faults & Fault.BAD_INPUT
    assert health.last_state.seq == 13


def test_a_state_whose_seq_and_time_do_not_advance_together_is_dropped(alone):
    """A forged (or multiply corrupted) state far ahead would make every real one look old:
    seq and utime must advance together (one state per period)."""
    health = alone.daemon.health
    for seq in range(5):
        alone.status_after(_state(seq))
    jump = _state(5)
    jump.utime += 10**9  # 1000 s ahead with the next seq
    alone.status_after(jump)
    ahead = _state(10**6)
    ahead.utime = _state(5).utime  # seq a million ahead, the time of the next state
    alone.status_after(ahead)
    assert health.streams.state_guard.dropped[protocol.JUMP] == 2 and health.last_state.seq == 4
    alone.status_after(_state(7))  # two states lost on the link: still consistent
    assert health.last_state.seq == 7


def test_the_daemon_locks_onto_one_robot_and_follows_a_restarted_one(alone):
    """States of another boot id are dropped while the robot in use is alive (they
    interleave with its own); after RELOCK_STATES of them in a row (the robot restarted,
    its clock and seq from 0) the daemon takes the new robot."""
    health = alone.daemon.health
    for seq in range(100, 110):
        alone.status_after(_state(seq))
        alone.status_after(_state(seq - 100, boot_id=8))  # another robot on the URL
    assert health.streams.state_guard.dropped[protocol.OTHER_SOURCE] == 10 and health.last_state.boot_id == 7
    for seq in range(10, 10 + RELOCK_STATES):  # only the other one from now on
        alone.status_after(_state(seq, boot_id=8))
    assert health.last_state.boot_id == 8 and health.last_state.seq == 10 + RELOCK_STATES - 1
    assert health.streams.state_guard.relocks == 1


def test_replayed_vicon_frames_and_height_maps_are_dropped(alone):
    health = alone.daemon.health
    tp = alone.tp
    for seq in range(3):
        m = valid_message(transport.CH_MOCAP, seq)
        m.frame_number, m.utime = 100 + seq, 10_000 * (seq + 1)
        tp.publish(transport.CH_MOCAP, m)
        h = valid_message(transport.CH_HEIGHTMAP, (50, 60, 40)[seq])  # the third is older
        h.utime = (10**7, 2 * 10**7, 10**6)[seq]
        tp.publish(transport.CH_HEIGHTMAP, h)
        alone.status_after(_state(seq))
    old = valid_message(transport.CH_MOCAP, 1)
    old.frame_number, old.utime = 101, 20_000  # a replay of the second frame
    tp.publish(transport.CH_MOCAP, old)
    got = alone.status_after(_state(3))
    assert health.streams.mocap_guard.dropped[protocol.OLD] == 1 and got.faults & Fault.BAD_INPUT
    maps = health.streams.heightmap_guard
    assert maps.dropped[protocol.OLD] == 1 and maps.number == 60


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
        alone.status_after(_state(k))
        return health.heightmap

    first = deliver(0, heights)
    assert first is not None and deliver(1, heights) is first  # resent: kept
    heights[3, 4] = 0.02
    changed = deliver(2, heights)
    assert changed is not first and changed.heights[4, 3] == np.float32(0.02)


def test_a_robot_obeying_or_refusing_another_session_is_a_fault(alone):
    """FOREIGN_COMMAND while the robot obeys another session than this daemon's, and on the
    state where its count of refused foreign or jumping commands grew (someone else
    commands it; the robot refused them)."""
    own = alone.daemon.session
    assert alone.status_after(_state(100)).session == own != 0  # its statuses name it
    cases = [  # (session echoed, foreign_commands, seq_jumps) -> FOREIGN_COMMAND
        ((0, 0, 0), False), ((own, 0, 0), False), ((own + 1, 0, 0), True), ((own, 0, 0), False),
        ((own, 3, 0), True), ((own, 3, 0), False), ((own, 3, 1), True), ((own, 3, 1), False)]
    for k, ((session, foreign, jumps), expected) in enumerate(cases):
        st = _state(101 + k)
        st.session, st.foreign_commands, st.seq_jumps = session, foreign, jumps
        assert bool(alone.status_after(st).faults & Fault.FOREIGN_COMMAND) == expected, k


def test_joint_saturation_and_motion_limits_show_as_faults(alone):
    """issue 17 item 7: a joint's TORQUE_SATURATED / AT_MOTION_LIMIT (robot_state_t.joint_flags)
    show as ROBOT_SATURATED / ROBOT_AT_LIMIT, reported, not SAFE."""
    assert not (Fault.ROBOT_SATURATED | Fault.ROBOT_AT_LIMIT) & SAFE_FAULTS
    for k, (flag, fault) in enumerate(((robot_state_t.TORQUE_SATURATED, Fault.ROBOT_SATURATED),
                                       (robot_state_t.AT_MOTION_LIMIT, Fault.ROBOT_AT_LIMIT),
                                       (0, Fault(0)))):
        st = _state(k)
        st.joint_flags = [0] * 7 + [flag] + [0] * 4
        got = Fault(alone.status_after(st).faults) & (Fault.ROBOT_SATURATED | Fault.ROBOT_AT_LIMIT)
        assert got == fault, k


def test_a_robot_another_live_host_commands_is_not_taken_over(alone):
    """A second daemon does not re-enable a robot that froze while another session commanded
    it (TAKEOVER_QUIET_S); once that host has been quiet longer it may (a restart)."""
    health = alone.daemon.health
    assert health.may_take_over(0)
    st = _state(0)
    st.session = alone.daemon.session + 1  # running for another host
    alone.status_after(st)
    t = health.state_recv_ns
    assert not health.may_take_over(t + 1)
    assert health.may_take_over(t + round((TAKEOVER_QUIET_S + 0.1) * 1e9))


def test_vicon_ages_only_while_states_come(alone):
    """Real time, a fake host clock. A 200 ms stall of the robot, which here is also the
    VICON's source (sim_robot; fault campaign row 1b): the first state after it comes a
    few ms before the first VICON frame. Its tick is STALE_MOCAP-free (the walk resumes;
    it stood the robot up when VICON aged through the outage), but a VICON outage that
    outlasts the states' return is still caught after ``mocap_timeout_ms``."""
    from lddaemon.daemon.supervisor import Mode

    health = alone.daemon.health
    health.lockstep = False
    health.supervisor.mode = Mode.BALANCING  # the standing modes watch VICON
    clock = [0]
    alone.tp.clock_ns = lambda: clock[0]
    ms = 1_000_000

    def tick(t_ms: float, state_seq: int | None, mocap_seq: int | None) -> Fault:
        clock[0] = int(t_ms * ms)
        if mocap_seq is not None:
            m = valid_message(transport.CH_MOCAP, mocap_seq)
            m.frame_number, m.utime = mocap_seq, 10_000 * (mocap_seq + 1)
            m.capture_utime = m.utime - 5_000  # VICON's own latency: 5 ms
            alone.tp.publish(transport.CH_MOCAP, m)
        if state_seq is not None:
            alone.tp.publish(transport.CH_STATE, _state(state_seq))
        alone.tp.drain(0.0)
        return health.observe(clock[0], overran=False, control_failed=False, sent_seq=0,
                              R_WB_plan=None).faults

    for k in range(10):  # 100 ms of states and VICON frames
        assert not tick(10 * k, k, k) & Fault.STALE_MOCAP
    assert tick(150, None, None) & Fault.STALE_STATE  # the robot stalls 200 ms
    back = tick(300, 30, None)  # its first state, the VICON frame still on its way
    assert not back & (Fault.STALE_MOCAP | Fault.STALE_STATE), back
    assert not tick(302, None, 30) & Fault.STALE_MOCAP
    for k in range(31, 42):  # VICON stops, the states go on: stale once 100 ms pass
        faults = tick(10 * k, k, None)
        assert bool(faults & Fault.STALE_MOCAP) == (10 * k - 302 + 5 > health.safety.mocap_timeout_ms), k
