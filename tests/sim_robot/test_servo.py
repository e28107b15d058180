"""The servo law against an independent per-joint re-implementation, the
robot-side command checks and the watchdog state machine."""

import numpy as np
import pytest

from lddaemon.core.protocol import MAX_SEQ_JUMP, command_refusal
from lddaemon.core.robot import NUM_JOINTS, Q_MAX, Q_MIN
from sim_robot.servo import (
    AT_MOTION_LIMIT,
    LIMP,
    PD,
    TORQUE,
    TORQUE_SATURATED,
    USER_LIMIT,
    Servo,
    ServoCommand,
    servo_law,
)

EXACT = 1e-12  # [N m] same arithmetic up to summation order
TICK = 1.0 / 400.0
TIMEOUT = 0.05
LIMIT = np.full(NUM_JOINTS, 2.5)


def reference_torque(cmd, q, qd, f, limit):
    """Joint by joint, straight from the protocol text (littledog.md)."""
    tau, flags = np.zeros(12), np.zeros(12, int)
    for i in range(12):
        leg, j = divmod(i, 3)
        st = cmd.servo_type[i]
        if st == LIMP:
            continue
        if st == PD:
            t = cmd.k[i] * (cmd.q_d[i] - q[i]) + cmd.b[i] * (cmd.qd_d[i] - qd[i]) + cmd.ff_d[i]
            if all(cmd.servo_type[3 * leg + m] == PD for m in range(3)):
                t += sum(
                    cmd.force_gain[leg, j, c] * (f[leg, c] - cmd.f_d[leg, c]) for c in range(3)
                )
        else:
            t = cmd.tau_d[i]
        if t < cmd.tau_min[i] or t > cmd.tau_max[i]:
            flags[i] |= USER_LIMIT
            t = min(max(t, cmd.tau_min[i]), cmd.tau_max[i])
        if abs(t) > limit[i]:
            flags[i] |= TORQUE_SATURATED
            t = np.sign(t) * limit[i]
        tau[i] = t
    return tau, flags


def random_command(rng, types=None):
    c = ServoCommand()
    c.servo_type = (
        rng.integers(0, 3, 12).astype(np.int8) if types is None else np.full(12, types, np.int8)
    )
    c.q_d, c.qd_d = rng.normal(0, 0.5, 12), rng.normal(0, 1, 12)
    c.ff_d, c.tau_d = rng.normal(0, 0.5, 12), rng.normal(0, 2, 12)
    c.k, c.b = rng.uniform(0, 10, 12), rng.uniform(0, 0.2, 12)
    lo = rng.uniform(-3, 0, 12)
    c.tau_min, c.tau_max = lo, lo + rng.uniform(0, 4, 12)
    c.force_gain = rng.normal(0, 0.02, (4, 3, 3))
    c.f_d = rng.normal(0, 3, (4, 3))
    return c


@pytest.mark.parametrize("types", [None, LIMP, PD, TORQUE])
def test_servo_law_matches_reference(types):
    rng = np.random.default_rng(0)
    for _ in range(200):
        cmd = random_command(rng, types)
        q, qd, f = rng.normal(0, 0.5, 12), rng.normal(0, 1, 12), rng.normal(0, 5, (4, 3))
        tau, flags = np.zeros(12), np.zeros(12, np.int8)
        servo_law(cmd, q, qd, f, LIMIT, tau, flags)
        ref_tau, ref_flags = reference_torque(cmd, q, qd, f, LIMIT)
        np.testing.assert_allclose(tau, ref_tau, atol=EXACT)
        np.testing.assert_array_equal(flags, ref_flags)


def test_force_gain_sign_and_leg_gating():
    """error = measured - desired; only legs whose three joints are PD."""
    cmd = ServoCommand(servo_type=np.full(12, PD, np.int8))
    cmd.force_gain[0] = np.eye(3) * 0.01
    cmd.force_gain[1] = np.eye(3) * 0.01
    cmd.servo_type[3] = TORQUE  # FR no longer all-PD: its force term is off
    cmd.f_d[:] = [0, 0, 5.0]
    f = np.tile([1.0, 0, 7.0], (4, 1))
    tau, flags = np.zeros(12), np.zeros(12, np.int8)
    servo_law(cmd, np.zeros(12), np.zeros(12), f, LIMIT, tau, flags)
    np.testing.assert_allclose(tau[0:3], [0.01, 0.0, 0.02], atol=EXACT)
    np.testing.assert_allclose(tau[3:6], 0.0, atol=EXACT)


def test_saturation_and_flags():
    cmd = ServoCommand(servo_type=np.full(12, TORQUE, np.int8), tau_d=np.full(12, 3.0))
    cmd.tau_max[0] = 1.0
    cmd.servo_type[2] = LIMP
    cmd.tau_min[2] = 0.5  # ignored by a LIMP joint
    cmd.tau_max[2] = 0.7
    tau, flags = np.zeros(12), np.zeros(12, np.int8)
    servo_law(cmd, np.zeros(12), np.zeros(12), np.zeros((4, 3)), LIMIT, tau, flags)
    assert tau[0] == 1.0 and flags[0] == USER_LIMIT
    assert tau[1] == 2.5 and flags[1] == TORQUE_SATURATED
    assert tau[2] == 0.0 and flags[2] == 0


@pytest.mark.parametrize(
    "field,value,reason",
    [
        ("k", -1.0, "negative gain"),
        ("b", -0.1, "negative gain"),
        ("tau_min", 2000.0, "tau_min > tau_max"),
        ("leg_mode", 1, "CARTESIAN"),
        ("leg_mode", 7, "leg_mode[0] = 7 unknown"),
        ("servo_type", 9, "servo_type[0] = 9 unknown"),
    ],
)
def test_refused_commands(field, value, reason):
    # The servo refuses by the kernel's one rule (lddaemon.core.protocol.command_refusal).
    cmd = ServoCommand()
    getattr(cmd, field)[0] = value
    assert reason in command_refusal(cmd)
    servo = make_servo()
    assert not servo.receive(cmd, 0.0) and servo.refused and servo.mode == Servo.INITIAL


def make_servo():
    return Servo(LIMIT, Q_MIN, Q_MAX, TIMEOUT, 3.0, 0.05, 0.01)


def pd_command(seq, reenable=False, session=0):
    return ServoCommand(
        servo_type=np.full(12, PD, np.int8), k=np.full(12, 5.0), seq=seq, reenable=reenable,
        session=session,
    )


def test_watchdog_freezes_and_reenables():
    servo = make_servo()
    q = np.linspace(-0.3, 0.3, 12)
    t = 0.0
    assert servo.receive(pd_command(0), t)
    freeze_t = None
    for n in range(1, 100):
        t = n * TICK
        servo.update(t, q, np.zeros(12), np.zeros((4, 3)))
        if servo.frozen:
            freeze_t = t
            break
    assert freeze_t is not None and abs(freeze_t - TIMEOUT) <= TICK + 1e-12
    assert servo.watchdog_tripped
    # the hold: PD to the angles at the moment of freezing, zero velocity, frozen gains
    np.testing.assert_array_equal(servo.command.q_d, q)
    assert np.all(servo.command.k == 3.0) and np.all(servo.command.b == 0.05)
    tau = servo.update(t + TICK, q + 0.1, np.zeros(12), np.zeros((4, 3)))
    np.testing.assert_allclose(tau, -0.3, atol=EXACT)
    # set points are ignored until reenable
    assert not servo.receive(pd_command(1), t)
    assert servo.frozen
    assert servo.receive(pd_command(2, reenable=True), t)
    assert servo.mode == Servo.RUNNING and servo.watchdog_tripped  # WATCHDOG latches


def test_late_packet_dropped():
    servo = make_servo()
    assert servo.receive(pd_command(5), 0.0)
    assert not servo.receive(pd_command(4), 0.0)
    assert servo.late_packets == 1 and servo.applied_seq == 5


def test_the_robot_obeys_the_session_that_enabled_it():
    """docs/lcm.md, "Who may move the robot": the first command binds the robot to its
    session; another session's commands are refused and counted while it runs, also with
    reenable; once it is FROZEN a reenable command of any session takes it."""
    servo = make_servo()
    assert servo.receive(pd_command(10, session=111), 0.0) and servo.session == 111
    assert not servo.receive(pd_command(11, session=222), 0.0)
    assert not servo.receive(pd_command(12, reenable=True, session=222), 0.0)
    assert servo.foreign_commands == 2 and servo.applied_seq == 10 and servo.session == 111
    assert servo.receive(pd_command(11, session=111), 0.005)
    servo.update(0.2, np.zeros(12), np.zeros(12), np.zeros((4, 3)))  # no command: frozen
    assert servo.frozen
    assert not servo.receive(pd_command(1, session=222), 0.2) and servo.frozen  # no reenable
    assert servo.receive(pd_command(1, reenable=True, session=222), 0.2)  # a host taking over
    assert servo.session == 222 and servo.applied_seq == 1 and not servo.frozen
    assert not servo.receive(pd_command(12, session=111), 0.2) and servo.foreign_commands == 4


def test_a_seq_far_ahead_is_refused_a_replay_is_late():
    servo = make_servo()
    assert servo.receive(pd_command(100, session=5), 0.0)
    assert not servo.receive(pd_command(100 + MAX_SEQ_JUMP + 1, session=5), 0.0)
    assert servo.seq_jumps == 1 and servo.applied_seq == 100
    assert not servo.receive(pd_command(100, session=5), 0.0)  # a replay of the one in force
    assert servo.late_packets == 1
    assert servo.receive(pd_command(100 + MAX_SEQ_JUMP, session=5), 0.0)  # lost commands: in bounds
    assert servo.applied_seq == 100 + MAX_SEQ_JUMP


def test_motion_limit_flag():
    servo = make_servo()
    q = np.zeros(12)
    q[0] = Q_MAX[0]
    assert servo.joint_flags(q)[0] & AT_MOTION_LIMIT and not servo.joint_flags(q)[1]
