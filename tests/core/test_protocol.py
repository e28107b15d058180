"""lddaemon.core.protocol: validators, safe constructors, numpy <-> message helpers."""

from __future__ import annotations

import math
import time

import ldlcm
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from lddaemon.core import protocol as p
from lddaemon.core import robot
from lddaemon.core.transport import Transport
from sim_robot.protocol import command_from_msg

CMD = ldlcm.robot_command_t


# --- constructors -------------------------------------------------------------

def test_new_command_is_safe_and_valid():
    cmd = p.new_command(seq=3, utime=7)
    assert (cmd.seq, cmd.utime, cmd.state_seq, cmd.state_utime, cmd.reenable) == (3, 7, -1, -1, 0)
    assert list(cmd.servo_type) == [CMD.LIMP] * 12
    assert list(cmd.tau_min) == [-1000.0] * 12 and list(cmd.tau_max) == [1000.0] * 12
    assert list(cmd.leg_mode) == [CMD.INDEPENDENT] * 4
    for name in ("q_d", "qd_d", "ff_d", "k", "b", "tau_d"):
        assert list(getattr(cmd, name)) == [0.0] * 12, name
    assert np.count_nonzero(cmd.force_gain) == 0 and np.count_nonzero(cmd.f_d) == 0
    assert p.validate_robot_command(cmd) is None and p.command_refusal(cmd) is None
    assert CMD.decode(cmd.encode()).encode() == cmd.encode()
    # Two commands never share arrays (a fill of one must not leak into the other).
    other = p.new_command()
    other.force_gain[0][0][0] = 1.0
    assert cmd.force_gain[0][0][0] == 0.0


def test_new_state_and_new_mocap_are_valid():
    assert p.validate_robot_state(p.new_state()) is None
    m = p.new_mocap(num_markers=3, num_boards=2)
    assert p.validate_mocap(m) is None
    assert ldlcm.mocap_t.decode(m.encode()).num_markers == 3


# --- validators ---------------------------------------------------------------

def _state(**fields):
    msg = p.new_state()
    for name, value in fields.items():
        setattr(msg, name, value)
    return msg


@pytest.mark.parametrize("fields, needle", [
    ({"imu_quat": [0.0, 0.0, 0.0, 1.01]}, "imu_quat"),
    ({"q": [0.0] * 11 + [5.0]}, "q[11]"),
    ({"qd": [0.0] * 5 + [-150.0] + [0.0] * 6}, "qd"),
    ({"foot_force": [[0.0, 0.0, 6.7]] * 3 + [[0.0, 0.0, 500.0]]}, "foot_force"),
    ({"joint_flags": [0] * 4 + [64] + [0] * 7}, "joint_flags[4]"),
    ({"status": 1 << 10}, "status"),
    ({"imu_gyro": [0.0, 60.0, 0.0]}, "imu_gyro"),
    ({"tau": [200.0] + [0.0] * 11}, "tau"),
    ({"battery_voltage": -1.0}, "battery_voltage"),
    ({"seq": -5}, "seq"),
    ({"late_packets": -1}, "late_packets"),
])
def test_validate_robot_state_refuses_with_a_reason(fields, needle):
    reason = p.validate_robot_state(_state(**fields))
    assert reason is not None and needle in reason


def test_state_at_the_joint_limits_is_accepted():
    assert p.validate_robot_state(_state(q=robot.Q_MAX.tolist())) is None
    assert p.validate_robot_state(_state(q=robot.Q_MIN.tolist())) is None
    # float32-rounded unit quaternion
    quat = np.float32(np.array([0.1, -0.2, 0.3, 0.9]) / np.linalg.norm([0.1, -0.2, 0.3, 0.9]))
    assert p.validate_robot_state(_state(imu_quat=quat.astype(float).tolist())) is None


@settings(max_examples=200, deadline=None)
@given(st.lists(st.floats(-1e3, 1e3), min_size=12, max_size=12),
       st.lists(st.floats(-300.0, 300.0), min_size=12, max_size=12),
       st.integers(-3, 2**8))
def test_fast_path_agrees_with_the_field_by_field_reason(q, ff, status):
    # validate_* first runs a cheap combined test; it must accept exactly
    # what the field-by-field check accepts.
    msg = _state(q=q, foot_force=[ff[0:3], ff[3:6], ff[6:9], ff[9:12]], status=status,
                 qd=[x / 5 for x in q])
    assert (p.validate_robot_state(msg) is None) == (p.robot_state_reason(msg) is None)


def test_validate_mocap():
    m = p.new_mocap(num_markers=2)
    assert p.validate_mocap(m) is None  # never-seen bodies may hold any quaternion
    m.trunk_age = 0
    m.trunk_quat = [0.0, 0.0, 0.0, 0.5]
    assert "trunk quat" in p.validate_mocap(m)
    m.trunk_quat = [0.0, 0.0, math.sqrt(0.5), math.sqrt(0.5)]
    assert p.validate_mocap(m) is None
    m.marker_age = [0]  # length inconsistent with num_markers
    assert "marker_age" in p.validate_mocap(m)
    m = p.new_mocap(num_boards=1)
    m.board_age = [3]
    m.board_quat = [[0.0, 0.0, 0.0, 0.0]]
    assert "board[0] quat" in p.validate_mocap(m)
    m = p.new_mocap()
    m.lower_leg_age = [0, 0, -2, 0]
    assert "age -2" in p.validate_mocap(m)


def test_validate_robot_command_shapes_and_codes():
    cmd = p.new_command()
    cmd.q_d = [0.0] * 11
    assert "q_d" in p.validate_robot_command(cmd)
    cmd = p.new_command()
    cmd.force_gain[2] = [[0.0] * 3, [0.0] * 2, [0.0] * 3]
    assert "force_gain[2][1]" in p.validate_robot_command(cmd)
    cmd = p.new_command()
    cmd.servo_type[5] = 3
    assert "servo_type[5]" in p.validate_robot_command(cmd)
    cmd = p.new_command()
    cmd.leg_mode[1] = 2
    assert "leg_mode[1]" in p.validate_robot_command(cmd)
    cmd = p.new_command()
    cmd.reenable = 2
    assert "reenable" in p.validate_robot_command(cmd)


def test_command_refusal_is_the_robots_rule_not_a_wire_error():
    for mutate, needle in [(lambda c: c.k.__setitem__(4, -1.0), "negative gain"),
                           (lambda c: c.b.__setitem__(0, -0.1), "negative gain"),
                           (lambda c: (c.tau_min.__setitem__(2, 1.0),
                                       c.tau_max.__setitem__(2, 0.0)), "tau_min > tau_max"),
                           (lambda c: c.leg_mode.__setitem__(3, CMD.CARTESIAN), "CARTESIAN")]:
        cmd = p.new_command()
        mutate(cmd)
        assert p.validate_robot_command(cmd) is None  # delivered to the robot...
        assert needle in p.command_refusal(cmd)  # ...which refuses it


def test_validate_operator_command():
    m = ldlcm.operator_command_t()
    for code in p.OPERATOR_COMMANDS:
        m.command = code
        assert p.validate_operator_command(m) is None
    m.command = 0
    assert "unknown" in p.validate_operator_command(m)
    m.command, m.name = ldlcm.operator_command_t.SET_PARAM, "x" * 300
    assert "name" in p.validate_operator_command(m)


def test_validate_walk_commands():
    C = ldlcm.operator_command_t
    m = C()
    m.command, m.pose, m.twist, m.duration = C.GOTO, [2.0, -1.0, 3.0], [0.0] * 3, 0.0
    assert p.validate_operator_command(m) is None
    m.pose = [p.POSITION_MAX * 2, 0.0, 0.0]
    assert "pose" in p.validate_operator_command(m)
    m.command, m.pose, m.twist, m.duration = C.VELOCITY, [0.0] * 3, [0.06, 0.0, 0.1], 20.0
    assert p.validate_operator_command(m) is None
    m.twist = [5.0, 0.0, 0.0]
    assert "twist" in p.validate_operator_command(m)
    m.twist, m.duration = [0.06, 0.0, 0.1], -1.0
    assert "duration" in p.validate_operator_command(m)


def test_validate_heightmap():
    m = ldlcm.heightmap_t()
    m.nx, m.ny, m.resolution = 2, 3, 0.01
    m.height = [[0.0] * 3, [0.01] * 3]
    assert p.validate_heightmap(m) is None
    m.resolution = 0.0
    assert "resolution" in p.validate_heightmap(m)
    m.resolution, m.ny = 0.01, 4
    assert "height" in p.validate_heightmap(m)
    m.nx, m.ny = 2000, 2000
    assert "cells" in p.validate_heightmap(m)


def test_every_input_type_has_a_validator():
    for name in ("robot_state_t", "mocap_t", "robot_command_t", "operator_command_t",
                 "heightmap_t", "param_reply_t", "daemon_status_t"):
        assert getattr(ldlcm, name) in p.VALIDATORS, name
    assert ldlcm.sim_truth_t not in p.VALIDATORS


def test_validators_plug_into_the_transport():
    tr = Transport("memq://")
    inbox = tr.subscribe("S", ldlcm.robot_state_t, validator=p.VALIDATORS[ldlcm.robot_state_t])
    tr.publish("S", _state(q=[9.0] * 12))
    tr.publish("S", _state(seq=4))
    tr.drain()
    assert inbox.msg.seq == 4 and tr.rejected == {"out_of_range": 1}
    assert "q[0]" in tr.last_reject["S"]


# --- numpy <-> message --------------------------------------------------------

def test_state_arrays_round_trip_in_place():
    rng = np.random.default_rng(0)
    q, qd, tau = rng.normal(size=(3, 12))
    ff = rng.normal(size=(4, 3))
    msg = p.fill_state(p.new_state(seq=11, utime=22), q=q, qd=qd, tau=tau, foot_force=ff,
                       imu_quat=[0.0, 0.0, 0.0, 1.0], imu_gyro=[0.1, 0.2, 0.3],
                       imu_acc=[0.0, 0.0, 9.81])
    msg = ldlcm.robot_state_t.decode(msg.encode())
    out = p.StateArrays()
    buffers = (out.q, out.foot_force)
    assert p.state_to_arrays(msg, out) is out
    assert out.q is buffers[0] and out.foot_force is buffers[1]  # no reallocation
    np.testing.assert_array_equal(out.q, q)
    np.testing.assert_array_equal(out.qd, qd)
    np.testing.assert_array_equal(out.tau, tau)
    np.testing.assert_array_equal(out.foot_force, ff)  # [leg][xyz]
    np.testing.assert_array_equal(out.imu_gyro, [0.1, 0.2, 0.3])
    assert (out.seq, out.utime, out.command_seq) == (11, 22, -1)


def test_fill_command_and_back():
    rng = np.random.default_rng(1)
    gains = rng.normal(size=(4, 3, 3))
    cmd = p.fill_command(p.new_command(), servo_type=CMD.PD, q_d=rng.normal(size=12),
                         k=np.full(12, 3.0), force_gain=gains, f_d=rng.normal(size=(4, 3)))
    assert list(cmd.servo_type) == [CMD.PD] * 12
    # [leg][joint][component]: leg 2, row HIP_RY, column z
    assert cmd.force_gain[2][robot.HIP_RY][2] == gains[2, robot.HIP_RY, 2]
    back = command_from_msg(CMD.decode(cmd.encode()))  # the robot's own decoding
    np.testing.assert_array_equal(back.force_gain, gains)
    np.testing.assert_array_equal(back.k, np.full(12, 3.0))
    np.testing.assert_array_equal(back.tau_min, np.full(12, -1000.0))
    assert back.servo_type.dtype == np.int8 and back.leg_mode.tolist() == [0] * 4
    per_joint = np.array([CMD.LIMP, CMD.PD, CMD.TORQUE] * 4)
    assert list(p.fill_command(cmd, servo_type=per_joint).servo_type) == per_joint.tolist()


def test_fill_helpers_refuse_wrong_shapes_and_names():
    with pytest.raises(ValueError, match="q_d: shape"):
        p.fill_command(p.new_command(), q_d=np.zeros(11))
    with pytest.raises(ValueError, match="force_gain: shape"):
        p.fill_command(p.new_command(), force_gain=np.zeros((4, 9)))
    with pytest.raises(ValueError, match="no array field 'kp'"):
        p.fill_command(p.new_command(), kp=np.zeros(12))
    with pytest.raises(ValueError, match="foot_force: shape"):
        p.fill_state(p.new_state(), foot_force=np.zeros(12))


def test_height_grid_from_message_transposes_to_the_planners_grid():
    from lddaemon.planning.terrain import HeightMap  # the layout the daemon hands the planner

    m = ldlcm.heightmap_t()
    m.nx, m.ny, m.x0, m.y0, m.resolution = 3, 2, -1.0, 0.5, 0.1
    m.height = [[0.0, 0.0], [0.0, 0.04], [0.0, 0.0]]  # cell i=1 (x), j=1 (y) is raised
    grid = p.height_grid_from_message(ldlcm.heightmap_t.decode(m.encode()))
    assert grid.heights.shape == (2, 3) and grid.resolution == pytest.approx(0.1)
    np.testing.assert_array_equal(grid.origin, [-1.0, 0.5])
    assert grid.heights[1, 1] == pytest.approx(0.04, abs=1e-6)  # row along y, column along x
    hm = HeightMap(grid.origin, grid.resolution, grid.heights)
    assert hm.height_at([-1.0 + 0.1, 0.5 + 0.1]) == pytest.approx(0.04, abs=1e-6)  # float32 cell
    assert hm.height_at([-1.0, 0.5]) == 0.0
    m.nx, m.height = 1, [[0.0, 0.0]]
    assert p.height_grid_from_message(m) is None


def test_the_operator_rule_takes_advancing_commands_and_drops_replays():
    """docs/lcm.md, "Operator commands": a replayed (or older) seq is dropped, a seq from
    beyond OPERATOR_AHEAD_S is dropped, and a near-future seq raises the bar only to the
    daemon's clock, so the next honest command is still taken."""
    now = 1_800_000_000_000_000  # [us]
    g = p.OperatorGuard()
    assert g.admit(now - 10, now) is None  # the first command: taken
    assert g.admit(now - 10, now + 1) == p.REPEATED  # played back
    assert g.admit(now - 11, now + 2) == p.REPEATED  # older
    assert g.admit(now + int(p.OPERATOR_AHEAD_S * 1e6) + 1, now) == p.AHEAD
    assert g.admit(now + 3_000_000, now + 5) is None  # corrupted, 3 s ahead: taken ...
    assert g.bar == now + 5  # ... but the bar only moves to the daemon's clock
    assert g.admit(now + 100, now + 200) is None  # an honest sender 95 us later
    assert g.dropped == {p.REPEATED: 2, p.AHEAD: 1}


def test_operator_seqs_advance_with_the_wall_clock_and_never_repeat():
    seqs = [p.next_operator_seq(0)]
    for _ in range(1000):  # faster than the clock's microsecond: +1 each
        seqs.append(p.next_operator_seq(seqs[-1]))
    assert all(b > a for a, b in zip(seqs[:-1], seqs[1:], strict=True))
    assert abs(seqs[0] - time.time_ns() // 1000) < 60_000_000
    assert p.next_operator_seq(10**18) == 10**18 + 1  # a clock gone back: still later
