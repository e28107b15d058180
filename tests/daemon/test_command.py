"""The LD_COMMAND the daemon fills: LIMP, the damped hold, the stamp of what it answers."""

from __future__ import annotations

import ldlcm
import numpy as np

from lddaemon.core import protocol, robot, transport
from lddaemon.daemon.command import CommandWriter
from lddaemon.daemon.config import load_configs

from . import harness

SAFETY = load_configs().daemon.safety
TAU_LIMIT = np.full(robot.NUM_JOINTS, 0.9)  # [N m] any limits: they are passed through


def writer_and_inbox() -> tuple[CommandWriter, transport.Inbox, transport.Transport]:
    tp = transport.Transport("memq://")
    inbox = tp.subscribe(transport.CH_COMMAND, ldlcm.robot_command_t)
    return CommandWriter(tp, SAFETY, TAU_LIMIT), inbox, tp


def test_the_safe_command_is_limp_before_any_state_then_holds_the_measured_posture():
    w, inbox, tp = writer_and_inbox()
    try:
        w.fill_safe(None)
        w.publish(5_000_000, None, reenable=False)
        tp.drain(0.0)
        c = inbox.take()
        assert list(c.servo_type) == [ldlcm.robot_command_t.LIMP] * robot.NUM_JOINTS
        assert (c.seq, c.state_seq, c.state_utime, c.utime, c.reenable) == (1, -1, -1, 5_000, 0)
        assert list(c.tau_max) == list(TAU_LIMIT) and list(c.tau_min) == list(-TAU_LIMIT)
        state = protocol.new_state(seq=7, utime=70_000)
        state.q = list(np.linspace(-0.5, 0.5, robot.NUM_JOINTS))
        w.fill_safe(state)
        w.publish(6_000_000, state, reenable=True)
        tp.drain(0.0)
        c = inbox.take()
        assert harness.is_hold_command(c, state.q, SAFETY.hold_kp, SAFETY.hold_kd)
        assert (c.seq, c.state_seq, c.state_utime, c.reenable) == (2, 7, 70_000, 1)
        w.resend()  # lockstep: the same message again (a refilled one with the same seq would
        tp.drain(0.0)  # be dropped by the robot's transport as inconsistent)
        again = inbox.take()
        assert again is not None and again.encode() == c.encode()  # not stamped again
        # The posture stays held: the next hold without a posture, and LIMP's set point.
        w.fill_hold()
        assert harness.is_hold_command(w.msg, state.q, SAFETY.hold_kp, SAFETY.hold_kd)
        w.fill_limp()
        assert list(w.msg.q_d) == list(state.q) and not any(w.msg.k) and not any(w.msg.b)
    finally:
        tp.close()


def test_the_hold_of_a_posture_beyond_the_joint_limits_stays_within_them():
    """A measured posture may lie a little beyond a limit (a fallen robot, encoder overshoot:
    the live fuzz found hip_rx at -0.602 rad, limit -0.6); the hold command never does."""
    w, inbox, tp = writer_and_inbox()
    try:
        q = (robot.Q_MIN - 0.01).copy()
        q[1::3] = robot.Q_MAX[1::3] + 0.01
        w.fill_hold(q)
        assert (w.q_d >= robot.Q_MIN).all() and (w.q_d <= robot.Q_MAX).all()
        np.testing.assert_array_equal(w.q_d[0::3], robot.Q_MIN[0::3])
        np.testing.assert_array_equal(w.q_d[1::3], robot.Q_MAX[1::3])
    finally:
        tp.close()


def test_the_set_points_last_filled_become_the_held_posture():
    """CommandWriter.hold_here (F28): after a landing, the damped hold holds where it landed."""
    w, _, tp = writer_and_inbox()
    try:
        w.fill_hold(np.zeros(robot.NUM_JOINTS))
        landed = np.linspace(-0.4, 0.4, robot.NUM_JOINTS)
        w.msg.q_d = list(landed)  # as the landing's servo set points leave it
        w.hold_here()
        w.fill_hold()
        assert harness.is_hold_command(w.msg, landed, SAFETY.hold_kp, SAFETY.hold_kd)
    finally:
        tp.close()
