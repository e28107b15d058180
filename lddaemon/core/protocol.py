"""The robot protocol's rules, shared by the daemon and the simulator (no sockets).

Three things, all over the generated types of ``ldlcm`` (lcmtypes/*.lcm is
the reference for every field's unit, frame, sign and array order):

* **Validators** ``validate_<type>(msg) -> None | reason`` for
  ``Transport.subscribe(validator=...)``: plausibility of a *decoded* message
  (the transport has already dropped truncated, foreign and non-finite
  packets). ``VALIDATORS`` maps each type to its validator.
* **Constructors** ``new_command()``, ``new_state()``, ``new_mocap()`` with
  safe defaults, and :func:`command_refusal`, the robot's own rule for
  refusing a whole command.
* **Who may move the robot** (docs/lcm.md): :func:`command_admission`, the robot's
  rule for whose commands it applies (one session, sequence numbers that advance by at
  most ``MAX_SEQ_JUMP``), and :class:`StreamGuard`, the host's rule for the streams it
  reads (one source, numbers and time stamps that advance together);
  :func:`new_id` for session and boot ids.
* **numpy <-> message helpers** for the hot path: :class:`StateArrays` /
  :func:`state_to_arrays` (preallocated, filled in place), :func:`fill_state`,
  :func:`fill_command`; and :class:`HeightGrid` / :func:`height_grid_from_message`,
  the perceived terrain as plain arrays (the daemon makes the planner's
  ``HeightMap`` of it: the wire layer knows nothing of the planner).
  Arrays are in LittleDog API order: joints ``3 * leg + joint`` (12,), legs
  FL, FR, HL, HR; quaternions (x, y, z, w).
"""

from __future__ import annotations

import math
import operator
import secrets
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from ldlcm import (
    daemon_status_t,
    heightmap_t,
    mocap_t,
    operator_command_t,
    param_reply_t,
    robot_command_t,
    robot_state_t,
)

from lddaemon.core.robot import GRAVITY, NUM_JOINTS, NUM_LEGS, Q_MAX, Q_MIN

# --- plausibility bounds ------------------------------------------------------
# A value outside these is not a state of this robot but a corrupt or
# mis-scaled packet (units, byte order, a peer's bug).

# |norm - 1| of a quaternion. Senders normalise in double precision; an IMU
# or VICON quaternion passed through float32 is off by ~1e-7. 1e-3 is far
# above rounding and far below any real error.
QUAT_NORM_TOL = 1e-3
# Joint angle margin beyond the mechanical limits [rad] (robot.Q_MIN/Q_MAX):
# encoders and the simulator's soft limits overshoot the stops a little; a
# reading half a radian past a hard stop is garbage.
Q_LIMIT_MARGIN = 0.5
# |qd| [rad/s]: small geared hobby motors reach ~10 rad/s; 100 is impossible.
QD_MAX = 100.0
# |tau| [N m] reported after all limits: the motors saturate at a few N m
# (config/robot.yaml); 100 N m is a scaling error.
TAU_MAX = 100.0
# |foot force component| [N]: the robot weighs 27 N; 200 N is ~7x its weight, above the
# load cell's range, where a reading saturates (the simulator's: config/sim.yaml
# sensors.foot_force.range; an impact on a stiff contact passes 200 N unsaturated).
FOOT_FORCE_MAX = 200.0
# |angular rate component| [rad/s]: above a MEMS gyro's range, ~2000 deg/s = 35 rad/s.
GYRO_MAX = 50.0
# |specific force component| [m/s^2]: ~20 g, above a 16 g accelerometer range.
ACC_MAX = 200.0
# Battery voltage [V] and temperature [deg C]: plausible hardware envelopes.
VOLTAGE_RANGE = (0.0, 60.0)
TEMPERATURE_RANGE = (-40.0, 150.0)
# |position| [m] of anything motion capture or the height map reports: the
# capture volume is a few metres.
POSITION_MAX = 100.0
# Height map size [cells]: 10 m x 10 m at 1 cm; bounds the receiver's memory.
HEIGHTMAP_MAX_CELLS = 1_000_000
# Height maps a receiver decodes per second at most [1/s] (Transport max_rate_hz): the map
# comes at 1 Hz and is large (the simulator's: ~17 KB, ~0.6 ms to decode and validate here);
# a flood beyond this is dropped undecoded (the live fuzz at 1,000/s starved the daemon's
# loop to 25 Hz). A perception node may publish up to 10 Hz.
HEIGHTMAP_MAX_RATE_HZ = 20.0
# Longest operator name (controller or parameter path) [characters].
NAME_MAX = 256

STATUS_BITS = (robot_state_t.CALIBRATED | robot_state_t.FROZEN | robot_state_t.UNDERVOLTAGE
               | robot_state_t.KILLSWITCH | robot_state_t.WATCHDOG | robot_state_t.COMMAND_REFUSED)
JOINT_FLAG_BITS = (robot_state_t.TORQUE_SATURATED | robot_state_t.USER_LIMIT
                   | robot_state_t.AT_MOTION_LIMIT)
# The codes under their wire names, for the side that executes commands (sim_robot's
# servo, a hardware bridge): robot_command_t servo types and leg modes, robot_state_t
# joint flags.
LIMP, PD, TORQUE = robot_command_t.LIMP, robot_command_t.PD, robot_command_t.TORQUE
INDEPENDENT, CARTESIAN = robot_command_t.INDEPENDENT, robot_command_t.CARTESIAN
TORQUE_SATURATED, USER_LIMIT, AT_MOTION_LIMIT = (robot_state_t.TORQUE_SATURATED, robot_state_t.USER_LIMIT,
                                                 robot_state_t.AT_MOTION_LIMIT)
SERVO_TYPES = (LIMP, PD, TORQUE)
LEG_MODES = (INDEPENDENT, CARTESIAN)
_SERVO_SET = frozenset(SERVO_TYPES)
_LEG_MODE_SET = frozenset(LEG_MODES)
OPERATOR_COMMANDS = (operator_command_t.START, operator_command_t.STOP, operator_command_t.ESTOP,
                     operator_command_t.SET_SPEED, operator_command_t.SET_CONTROLLER,
                     operator_command_t.SET_PARAM, operator_command_t.GET_PARAM,
                     operator_command_t.STAND, operator_command_t.RESET, operator_command_t.GOTO,
                     operator_command_t.VELOCITY)
# Bounds of a VELOCITY command's twist (|v| [m/s], |w| [rad/s]) and duration [s]: well
# beyond what the crawl walks (the daemon clamps to its step limits), far below garbage.
TWIST_MAX = (1.0, 2.0)
DURATION_MAX_S = 86400.0

# Default user torque limits [N m] (littledog.md): restored when a joint goes LIMP.
TAU_LIMIT_DEFAULT = 1000.0

_Q_LO = (Q_MIN - Q_LIMIT_MARGIN).tolist()
_Q_HI = (Q_MAX + Q_LIMIT_MARGIN).tolist()

Validator = Callable[[Any], str | None]


# --- small checks (plain Python on tuples: faster than numpy for 3..12 values) --

def _shape_error(name: str, value: Any, shape: tuple[int, ...]) -> str | None:
    """None if ``value`` is nested sequences of ``shape``, else a reason."""
    if len(value) != shape[0]:
        return f"{name}: length {len(value)} != {shape[0]}"
    if len(shape) > 1:
        for i, row in enumerate(value):
            err = _shape_error(f"{name}[{i}]", row, shape[1:])
            if err:
                return err
    return None


def _quat_error(name: str, quat: Any) -> str | None:
    norm = math.sqrt(sum(x * x for x in quat))
    if abs(norm - 1.0) > QUAT_NORM_TOL:
        return f"{name}: |quat| = {norm:.6g}, not unit"
    return None


def _abs_error(name: str, values: Any, bound: float) -> str | None:
    # The transport has already rejected NaN, so max() is meaningful.
    worst = max(map(abs, values), default=0.0)
    if worst > bound:
        return f"{name}: |value| {worst:.6g} > {bound:g}"
    return None


def _range_error(name: str, value: float, lo: float, hi: float) -> str | None:
    if not lo <= value <= hi:
        return f"{name} = {value:.6g} outside [{lo:g}, {hi:g}]"
    return None


def _first(*errors: str | None) -> str | None:
    for e in errors:
        if e:
            return e
    return None


# --- validators ---------------------------------------------------------------

def validate_robot_state(msg: robot_state_t) -> str | None:
    """Plausibility of a robot_state_t (LD_STATE); None if it is acceptable.

    Runs every tick on the hot path: a cheap test of all bounds first; only a
    message that fails it is examined field by field for the reason.
    """
    qx, qy, qz, qw = msg.imu_quat
    ff = msg.foot_force
    ok = (msg.seq >= 0 and msg.command_seq >= -1 and not msg.status & ~STATUS_BITS
          and abs(math.sqrt(qx * qx + qy * qy + qz * qz + qw * qw) - 1.0) <= QUAT_NORM_TOL
          and max(map(abs, msg.imu_gyro)) <= GYRO_MAX
          and max(map(abs, msg.imu_acc)) <= ACC_MAX
          and max(map(abs, msg.qd)) <= QD_MAX
          and max(map(abs, msg.tau)) <= TAU_MAX
          and max(map(abs, ff[0] + ff[1] + ff[2] + ff[3])) <= FOOT_FORCE_MAX
          and VOLTAGE_RANGE[0] <= msg.battery_voltage <= VOLTAGE_RANGE[1]
          and TEMPERATURE_RANGE[0] <= msg.cpu_temperature <= TEMPERATURE_RANGE[1]
          and min(msg.skipped_cycles, msg.commands_received, msg.late_packets, msg.queued_packets) >= 0
          and not any(f & ~JOINT_FLAG_BITS for f in msg.joint_flags)
          and all(map(_between, _Q_LO, msg.q, _Q_HI)))
    if ok:
        return None
    return robot_state_reason(msg) or "implausible robot_state_t"


def _between(lo: float, x: float, hi: float) -> bool:
    return lo <= x <= hi


def robot_state_reason(msg: robot_state_t) -> str | None:
    """Field-by-field form of :func:`validate_robot_state`: the first reason, or None."""
    err = _first(
        _range_error("seq", msg.seq, 0, math.inf),
        _range_error("command_seq", msg.command_seq, -1, math.inf),
        None if msg.status & ~STATUS_BITS == 0 else f"status has unknown bits 0x{msg.status:x}",
        _quat_error("imu_quat", msg.imu_quat),
        _abs_error("imu_gyro", msg.imu_gyro, GYRO_MAX),
        _abs_error("imu_acc", msg.imu_acc, ACC_MAX),
        _abs_error("qd", msg.qd, QD_MAX),
        _abs_error("tau", msg.tau, TAU_MAX),
        _abs_error("foot_force", [f for row in msg.foot_force for f in row], FOOT_FORCE_MAX),
        _range_error("battery_voltage", msg.battery_voltage, *VOLTAGE_RANGE),
        _range_error("cpu_temperature", msg.cpu_temperature, *TEMPERATURE_RANGE),
        _range_error("skipped_cycles", msg.skipped_cycles, 0, math.inf),
        _range_error("commands_received", msg.commands_received, 0, math.inf),
        _range_error("late_packets", msg.late_packets, 0, math.inf),
        _range_error("queued_packets", msg.queued_packets, 0, math.inf),
    )
    if err:
        return err
    for i, flags in enumerate(msg.joint_flags):
        if flags & ~JOINT_FLAG_BITS:
            return f"joint_flags[{i}] has unknown bits 0x{flags & 0xff:x}"
    for i, q in enumerate(msg.q):
        if not _Q_LO[i] <= q <= _Q_HI[i]:
            return f"q[{i}] = {q:.6g} beyond the joint limits [{_Q_LO[i]:g}, {_Q_HI[i]:g}]"
    return None


def validate_mocap(msg: mocap_t) -> str | None:
    """Consistency of a mocap_t (LD_MOCAP): counts, ages, unit quaternions where seen."""
    err = _first(
        _range_error("frame_number", msg.frame_number, 0, math.inf),
        _range_error("num_markers", msg.num_markers, 0, math.inf),
        _range_error("num_boards", msg.num_boards, 0, math.inf),
    )
    if err:
        return err
    n, b = msg.num_markers, msg.num_boards
    err = _first(
        _shape_error("marker_pos", msg.marker_pos, (n, 3)),
        _shape_error("marker_age", msg.marker_age, (n,)),
        _shape_error("board_id", msg.board_id, (b,)),
        _shape_error("board_pos", msg.board_pos, (b, 3)),
        _shape_error("board_quat", msg.board_quat, (b, 4)),
        _shape_error("board_age", msg.board_age, (b,)),
    )
    if err:
        return err
    bodies = [("trunk", msg.trunk_pos, msg.trunk_quat, msg.trunk_age)]
    for leg in range(NUM_LEGS):
        bodies.append((f"upper_leg[{leg}]", msg.upper_leg_pos[leg], msg.upper_leg_quat[leg],
                       msg.upper_leg_age[leg]))
        bodies.append((f"lower_leg[{leg}]", msg.lower_leg_pos[leg], msg.lower_leg_quat[leg],
                       msg.lower_leg_age[leg]))
    for i in range(b):
        bodies.append((f"board[{i}]", msg.board_pos[i], msg.board_quat[i], msg.board_age[i]))
    for name, pos, quat, age in bodies:
        if age < -1:
            return f"{name} age {age} < -1"
        if age >= 0:
            err = _first(_quat_error(f"{name} quat", quat),
                         _abs_error(f"{name} pos", pos, POSITION_MAX))
            if err:
                return err
    for i in range(n):
        if msg.marker_age[i] < -1:
            return f"marker_age[{i}] = {msg.marker_age[i]} < -1"
        if msg.marker_age[i] >= 0:
            err = _abs_error(f"marker_pos[{i}]", msg.marker_pos[i], POSITION_MAX)
            if err:
                return err
    return None


def validate_robot_command(msg: robot_command_t) -> str | None:
    """Wire-level sanity of a robot_command_t (LD_COMMAND): shapes and codes.

    Values the robot itself refuses (negative gains, tau_min > tau_max,
    CARTESIAN) are *not* dropped here: the robot receives them and reports
    COMMAND_REFUSED (see :func:`command_refusal`), and the simulator must do
    the same. Cheap test first, as :func:`validate_robot_state`.
    """
    fg = msg.force_gain
    ok = (all(len(getattr(msg, name)) == NUM_JOINTS for name in _JOINT_FIELDS)
          and len(msg.leg_mode) == NUM_LEGS and len(fg) == NUM_LEGS
          and all(len(r) == 3 and len(r[0]) == len(r[1]) == len(r[2]) == 3 for r in fg)
          and len(msg.f_d) == NUM_LEGS and all(len(r) == 3 for r in msg.f_d)
          and msg.seq >= 0 and msg.state_seq >= -1 and msg.reenable in (0, 1)
          and _SERVO_SET.issuperset(msg.servo_type) and _LEG_MODE_SET.issuperset(msg.leg_mode))
    if ok:
        return None
    return robot_command_reason(msg) or "implausible robot_command_t"


_JOINT_FIELDS = ("servo_type", "q_d", "qd_d", "ff_d", "k", "b", "tau_d", "tau_min", "tau_max")


def robot_command_reason(msg: robot_command_t) -> str | None:
    """Field-by-field form of :func:`validate_robot_command`: the first reason, or None."""
    err = _first(
        *(_shape_error(name, getattr(msg, name), (NUM_JOINTS,)) for name in _JOINT_FIELDS),
        _shape_error("leg_mode", msg.leg_mode, (NUM_LEGS,)),
        _shape_error("force_gain", msg.force_gain, (NUM_LEGS, 3, 3)),
        _shape_error("f_d", msg.f_d, (NUM_LEGS, 3)),
        _range_error("seq", msg.seq, 0, math.inf),
        _range_error("state_seq", msg.state_seq, -1, math.inf),
    )
    if err:
        return err
    if msg.reenable not in (0, 1):
        return f"reenable = {msg.reenable}, not 0 or 1"
    for i, s in enumerate(msg.servo_type):
        if s not in SERVO_TYPES:
            return f"servo_type[{i}] = {s} unknown"
    for i, m in enumerate(msg.leg_mode):
        if m not in LEG_MODES:
            return f"leg_mode[{i}] = {m} unknown"
    return None


def command_refusal(cmd: Any) -> str | None:
    """Why the robot refuses this whole command (littledog.md), or None: the one check.

    ``cmd``: a robot_command_t, or anything with its fields ``k``, ``b``,
    ``tau_min``, ``tau_max``, ``servo_type`` (12,) and ``leg_mode`` (4,) as
    sequences or numpy arrays (the simulated robot's ``sim_robot.servo.ServoCommand``).
    Refused: a negative k or b, tau_min > tau_max on any joint, a CARTESIAN (or
    unknown) leg mode, an unknown servo type. The refused command is not applied
    and the state reports ``COMMAND_REFUSED``. Unknown codes never arrive over
    LCM (:func:`validate_robot_command` drops them); a robot checks them anyway.
    """
    k, b, lo, hi = _plain(cmd.k), _plain(cmd.b), _plain(cmd.tau_min), _plain(cmd.tau_max)
    # Builtins on lists first (runs for every command the robot receives); the loop only
    # to name the joint.
    if min(k) < 0.0 or min(b) < 0.0:
        i = next(i for i in range(NUM_JOINTS) if k[i] < 0.0 or b[i] < 0.0)
        return f"negative gain on joint {i} (k={k[i]:g}, b={b[i]:g})"
    if any(map(operator.gt, lo, hi)):
        return f"tau_min > tau_max on joint {next(i for i in range(NUM_JOINTS) if lo[i] > hi[i])}"
    for leg, mode in enumerate(_plain(cmd.leg_mode)):
        if mode == CARTESIAN:
            return f"CARTESIAN leg mode on leg {leg} is not supported"
        if mode != INDEPENDENT:
            return f"leg_mode[{leg}] = {mode} unknown"
    types = _plain(cmd.servo_type)
    if not _SERVO_SET.issuperset(types):
        i = next(i for i, s in enumerate(types) if s not in _SERVO_SET)
        return f"servo_type[{i}] = {types[i]} unknown"
    return None


def _plain(values: Any) -> Any:
    """A numpy array as a list (Python's builtins are faster on 12 values); else as given."""
    return values.tolist() if isinstance(values, np.ndarray) else values


def validate_operator_command(msg: operator_command_t) -> str | None:
    """An operator_command_t (LD_OPERATOR) with a known code and a sane name."""
    if msg.command not in OPERATOR_COMMANDS:
        return f"unknown operator command {msg.command}"
    if len(msg.name) > NAME_MAX:
        return f"name longer than {NAME_MAX} characters"
    return _first(_shape_error("pose", msg.pose, (3,)), _shape_error("twist", msg.twist, (3,)),
                  _abs_error("pose", msg.pose[:2], POSITION_MAX),
                  _abs_error("twist", msg.twist[:2], TWIST_MAX[0]),
                  _abs_error("twist", msg.twist[2:], TWIST_MAX[1]),
                  None if 0.0 <= msg.duration <= DURATION_MAX_S
                  else f"duration {msg.duration:g} s not in [0, {DURATION_MAX_S:g}]")


def validate_heightmap(msg: heightmap_t) -> str | None:
    """A heightmap_t (LD_HEIGHTMAP): consistent nx * ny grid, resolution > 0."""
    if msg.nx < 0 or msg.ny < 0:
        return f"negative size nx={msg.nx}, ny={msg.ny}"
    if msg.nx * msg.ny > HEIGHTMAP_MAX_CELLS:
        return f"{msg.nx} x {msg.ny} cells > {HEIGHTMAP_MAX_CELLS}"
    err = _first(_shape_error("height", msg.height, (msg.nx, msg.ny)),
                 None if msg.resolution > 0.0 else f"resolution {msg.resolution:g} <= 0",
                 _abs_error("x0", (msg.x0,), POSITION_MAX),
                 _abs_error("y0", (msg.y0,), POSITION_MAX))
    if err:
        return err
    for i, row in enumerate(msg.height):
        err = _abs_error(f"height[{i}]", row, POSITION_MAX)
        if err:
            return err
    return None


def validate_param_reply(msg: param_reply_t) -> str | None:
    """A param_reply_t (LD_PARAM_REPLY): ok is 0 or 1."""
    return None if msg.ok in (0, 1) else f"ok = {msg.ok}, not 0 or 1"


def validate_daemon_status(msg: daemon_status_t) -> str | None:
    """A daemon_status_t (LD_STATUS): a known mode, swing leg -1..3."""
    if not daemon_status_t.WAITING <= msg.mode <= daemon_status_t.SAFE:
        return f"unknown mode {msg.mode}"
    if not -1 <= msg.swing_leg < NUM_LEGS:
        return f"swing_leg = {msg.swing_leg}"
    return None


VALIDATORS: dict[type, Validator] = {
    robot_state_t: validate_robot_state,
    mocap_t: validate_mocap,
    robot_command_t: validate_robot_command,
    operator_command_t: validate_operator_command,
    heightmap_t: validate_heightmap,
    param_reply_t: validate_param_reply,
    daemon_status_t: validate_daemon_status,
}
"""Validator of each type (sim_truth_t has none: it is never an input to the controller)."""


# --- who may move the robot ---------------------------------------------------------
# The rules of docs/lcm.md, "Who may move the robot"; the simulated robot's servo and the
# daemon's health monitor apply them, and a hardware bridge must do the same.

MAX_SEQ_JUMP = robot_command_t.MAX_SEQ_JUMP
# Why the robot drops a command before its content is looked at (robot_state_t counters)
FOREIGN, LATE, SEQ_JUMP = "foreign", "late", "seq_jump"


def new_id() -> int:
    """A random non-zero 62-bit id: a host's session, a robot's boot id."""
    return secrets.randbits(62) | 1


def command_admission(bound_session: int | None, applied_seq: int, frozen: bool, session: int, seq: int,
                      reenable: bool) -> str | None:
    """The robot's rule for a command of ``session`` with ``seq``: None if it may be
    applied (then the robot obeys ``session``), else FOREIGN, LATE or SEQ_JUMP.

    ``bound_session``: the session the robot obeys (None: none yet, it takes the first
    command's); ``applied_seq``: the seq in force; ``frozen``: its watchdog fired. A
    frozen robot is taken by a command with ``reenable``, of any session and seq (a
    restarted host). Otherwise only the bound session is obeyed, and its seq must be
    greater than the seq in force (else LATE: a replay or a reordered packet) and at most
    :data:`MAX_SEQ_JUMP` ahead (else SEQ_JUMP).
    """
    if bound_session is None or (frozen and reenable):
        return None
    if session != bound_session:
        return FOREIGN
    if seq <= applied_seq:
        return LATE
    if seq > applied_seq + MAX_SEQ_JUMP:
        return SEQ_JUMP
    return None


# Why the daemon drops an operator command (OperatorGuard)
REPEATED, AHEAD = "repeated", "ahead"
#: [s] how far ahead of the daemon's wall clock an operator command's seq may be (the
#: clocks of the operator's and the daemon's hosts must agree to within this).
OPERATOR_AHEAD_S = 5.0


def next_operator_seq(previous: int) -> int:
    """The seq of a sender's next operator command after ``previous``: the wall clock in
    microseconds, or ``previous + 1`` if that is not later (docs/lcm.md, "Operator
    commands"): a sender's seqs advance, and with the time, across its restarts too."""
    return max(previous + 1, time.time_ns() // 1000)


class OperatorGuard:
    """The daemon's rule for LD_OPERATOR (docs/lcm.md, "Operator commands").

    Senders number their commands from the wall clock (:func:`next_operator_seq`). A
    command is taken if its seq is greater than the bar (else REPEATED: a recorded or
    captured command played back, a reordered packet) and at most
    :data:`OPERATOR_AHEAD_S` of microseconds ahead of the daemon's wall clock (else AHEAD:
    a forged seq). A command taken raises the bar to its seq, at most to the daemon's
    clock: a seq from the near future (a corrupted one) then holds no later sender back.
    A daemon just started has no bar: it takes the first command within the time bound.
    Dropped commands are counted in ``dropped``.
    """

    def __init__(self):
        self.bar: int | None = None
        self.dropped: dict[str, int] = {REPEATED: 0, AHEAD: 0}

    def admit(self, seq: int, now_us: int) -> str | None:
        """None if the command ``seq`` is taken at the daemon's wall-clock time ``now_us``
        [us], else why it is dropped."""
        if seq > now_us + int(OPERATOR_AHEAD_S * 1e6):
            reason = AHEAD
        elif self.bar is not None and seq <= self.bar:
            reason = REPEATED
        else:
            self.bar = min(seq, now_us)
            return None
        self.dropped[reason] += 1
        return reason


# Why the host drops a message of a stream (StreamGuard)
OTHER_SOURCE, OLD, JUMP = "other_source", "old", "jump"


class StreamGuard:
    """The host's rule for one stream (robot states, VICON frames, height maps).

    Messages carry a source id (``robot_state_t.boot_id``; 0 where the type has none), a
    number (``seq``, ``frame_number``) and a time stamp (``utime`` [us]). A message is
    taken if it comes from the source locked onto and both its number and its time stamp
    are greater than those of the last one taken; with ``period_s`` (one message per
    period, as robot states) they must also advance together: the time advance within
    ``JUMP_TOLERANCE`` of (number advance x period), plus ``JUMP_SLACK_S``. Else it is
    dropped: OTHER_SOURCE, OLD (a replay, a reordered packet) or JUMP, counted in
    ``dropped``.

    The first message locks the guard onto its source. ``relock_after`` dropped messages
    in a row that form a stream of their own (one source, advancing) are a restarted
    sender (a new boot id, a VICON system counting from 0 again) or the stream after a
    forged jump: the guard takes the last of them, counted in ``relocks``. While the
    locked sender is alive its messages interleave with any other stream, which then
    never gets that far.
    """

    JUMP_TOLERANCE = 0.5  # [-] of the expected time advance (a lost message is still one period)
    JUMP_SLACK_S = 0.05  # [s] rounding of time stamps, a sender's scheduling

    def __init__(self, relock_after: int, period_s: float | None = None):
        self.relock_after = relock_after
        self.period_s = period_s
        self.source: int | None = None
        self.number = self.utime = 0
        self.dropped: dict[str, int] = {OTHER_SOURCE: 0, OLD: 0, JUMP: 0}
        self.relocks = 0
        self._run: tuple[int, int, int] | None = None  # source, number, utime of the last drop
        self._run_length = 0

    def _follows(self, number0: int, utime0: int, number: int, utime: int) -> str | None:
        if number <= number0 or utime <= utime0:
            return OLD
        if self.period_s is not None:
            expected = (number - number0) * self.period_s
            if abs((utime - utime0) * 1e-6 - expected) > self.JUMP_TOLERANCE * expected + self.JUMP_SLACK_S:
                return JUMP
        return None

    def admit(self, source: int, number: int, utime: int) -> str | None:
        """None if the message is taken (a relock included), else why it is dropped. The
        last message taken again (same source, number and time stamp: a lockstep resend)
        is taken: its receiver knows it is no news."""
        if source == self.source and number == self.number and utime == self.utime:
            return None
        if self.source is None:
            reason = None
        elif source != self.source:
            reason = OTHER_SOURCE
        else:
            reason = self._follows(self.number, self.utime, number, utime)
        if reason is not None:
            run = self._run
            if run is not None and run[0] == source and self._follows(run[1], run[2], number, utime) is None:
                self._run_length += 1
            else:
                self._run_length = 1
            self._run = (source, number, utime)
            if self._run_length < self.relock_after:
                self.dropped[reason] += 1
                return reason
            self.relocks += 1
        self.source, self.number, self.utime = source, number, utime
        self._run, self._run_length = None, 0
        return None


# --- constructors ---------------------------------------------------------------

def new_command(seq: int = 0, utime: int = 0) -> robot_command_t:
    """A robot_command_t that does nothing: every joint LIMP.

    tau_min / tau_max = -/+TAU_LIMIT_DEFAULT, legs INDEPENDENT, all set
    points, gains, force gains and desired forces zero, ``state_seq`` and
    ``state_utime`` -1 (computed from no state), ``reenable`` 0.
    """
    cmd = robot_command_t()
    cmd.utime = utime
    cmd.seq = seq
    cmd.state_seq = -1
    cmd.state_utime = -1
    cmd.reenable = 0
    cmd.servo_type = [robot_command_t.LIMP] * NUM_JOINTS
    cmd.tau_min = [-TAU_LIMIT_DEFAULT] * NUM_JOINTS
    cmd.tau_max = [TAU_LIMIT_DEFAULT] * NUM_JOINTS
    cmd.leg_mode = [robot_command_t.INDEPENDENT] * NUM_LEGS
    # The generated constructor already zeroes the remaining arrays; set them
    # explicitly so the defaults are visible here.
    for name in ("q_d", "qd_d", "ff_d", "k", "b", "tau_d"):
        setattr(cmd, name, [0.0] * NUM_JOINTS)
    cmd.force_gain = [[[0.0] * 3 for _ in range(3)] for _ in range(NUM_LEGS)]
    cmd.f_d = [[0.0] * 3 for _ in range(NUM_LEGS)]
    return cmd


def new_state(seq: int = 0, utime: int = 0) -> robot_state_t:
    """A robot_state_t of a calibrated robot at rest in the zero posture.

    Identity ``imu_quat`` (0, 0, 0, 1), ``imu_acc`` (0, 0, +9.81), no command
    seen yet (``command_seq`` = ``command_utime`` = -1), everything else zero.
    """
    st = robot_state_t()
    st.utime = utime
    st.seq = seq
    st.command_seq = -1
    st.command_utime = -1
    st.status = robot_state_t.CALIBRATED
    st.imu_quat = [0.0, 0.0, 0.0, 1.0]
    st.imu_acc = [0.0, 0.0, GRAVITY]
    return st


def new_mocap(num_markers: int = 0, num_boards: int = 0) -> mocap_t:
    """A mocap_t in which nothing has been seen: every age -1, identity quaternions."""
    m = mocap_t()
    m.trunk_quat = [0.0, 0.0, 0.0, 1.0]
    m.trunk_age = -1
    m.upper_leg_quat = [[0.0, 0.0, 0.0, 1.0] for _ in range(NUM_LEGS)]
    m.lower_leg_quat = [[0.0, 0.0, 0.0, 1.0] for _ in range(NUM_LEGS)]
    m.upper_leg_age = [-1] * NUM_LEGS
    m.lower_leg_age = [-1] * NUM_LEGS
    m.num_markers = num_markers
    m.marker_pos = [[0.0] * 3 for _ in range(num_markers)]
    m.marker_age = [-1] * num_markers
    m.num_boards = num_boards
    m.board_id = list(range(num_boards))
    m.board_pos = [[0.0] * 3 for _ in range(num_boards)]
    m.board_quat = [[0.0, 0.0, 0.0, 1.0] for _ in range(num_boards)]
    m.board_age = [-1] * num_boards
    return m


# --- numpy <-> message ------------------------------------------------------------

@dataclass
class StateArrays:
    """robot_state_t as numpy arrays, allocated once and refilled each tick.

    ``q``, ``qd``, ``tau`` (12,) [rad, rad/s, N m], API order;
    ``foot_force`` (4, 3) [N], ground on foot, lower-leg frame, leg order;
    ``imu_quat`` (4,) R_WB (x, y, z, w); ``imu_gyro`` (3,) w_WB_B [rad/s];
    ``imu_acc`` (3,) specific force in B [m/s^2]; ``joint_flags`` (12,) int.
    """

    q: np.ndarray = field(default_factory=lambda: np.zeros(NUM_JOINTS))
    qd: np.ndarray = field(default_factory=lambda: np.zeros(NUM_JOINTS))
    tau: np.ndarray = field(default_factory=lambda: np.zeros(NUM_JOINTS))
    foot_force: np.ndarray = field(default_factory=lambda: np.zeros((NUM_LEGS, 3)))
    imu_quat: np.ndarray = field(default_factory=lambda: np.array([0.0, 0.0, 0.0, 1.0]))
    imu_gyro: np.ndarray = field(default_factory=lambda: np.zeros(3))
    imu_acc: np.ndarray = field(default_factory=lambda: np.zeros(3))
    joint_flags: np.ndarray = field(default_factory=lambda: np.zeros(NUM_JOINTS, dtype=np.int8))
    seq: int = -1
    utime: int = -1
    status: int = 0
    command_seq: int = -1


def state_to_arrays(msg: robot_state_t, out: StateArrays | None = None) -> StateArrays:
    """Copy the sensor fields of ``msg`` into ``out`` (allocated if None) and return it."""
    if out is None:
        out = StateArrays()
    out.q[:] = msg.q
    out.qd[:] = msg.qd
    out.tau[:] = msg.tau
    out.foot_force[:] = msg.foot_force
    out.imu_quat[:] = msg.imu_quat
    out.imu_gyro[:] = msg.imu_gyro
    out.imu_acc[:] = msg.imu_acc
    out.joint_flags[:] = msg.joint_flags
    out.seq = msg.seq
    out.utime = msg.utime
    out.status = msg.status
    out.command_seq = msg.command_seq
    return out


def _as_list(name: str, value: Any, shape: tuple[int, ...]) -> list:
    arr = np.asarray(value, dtype=float)
    if arr.shape != shape:
        raise ValueError(f"{name}: shape {arr.shape}, expected {shape}")
    return arr.tolist()


_STATE_SHAPES = {
    "q": (NUM_JOINTS,), "qd": (NUM_JOINTS,), "tau": (NUM_JOINTS,), "q_d": (NUM_JOINTS,),
    "qd_d": (NUM_JOINTS,), "ff_d": (NUM_JOINTS,), "foot_force": (NUM_LEGS, 3),
    "imu_quat": (4,), "imu_gyro": (3,), "imu_acc": (3,),
}
_COMMAND_SHAPES = {
    "q_d": (NUM_JOINTS,), "qd_d": (NUM_JOINTS,), "ff_d": (NUM_JOINTS,), "k": (NUM_JOINTS,),
    "b": (NUM_JOINTS,), "tau_d": (NUM_JOINTS,), "tau_min": (NUM_JOINTS,),
    "tau_max": (NUM_JOINTS,), "force_gain": (NUM_LEGS, 3, 3), "f_d": (NUM_LEGS, 3),
}


def fill_state(msg: robot_state_t, **arrays: Any) -> robot_state_t:
    """Set float array fields of ``msg`` from numpy arrays; returns ``msg``.

    Keywords: ``q qd tau q_d qd_d ff_d`` (12,), ``foot_force`` (4, 3),
    ``imu_quat`` (4,), ``imu_gyro`` (3,), ``imu_acc`` (3,). A wrong name or
    shape raises ValueError (a bug in the caller, not a peer's fault).
    """
    return _fill(msg, _STATE_SHAPES, "fill_state", arrays)


def _fill(msg: Any, shapes: dict, caller: str, arrays: dict) -> Any:
    """Set the array fields ``arrays`` of ``msg``, checking names and shapes against ``shapes``."""
    for name, value in arrays.items():
        shape = shapes.get(name)
        if shape is None:
            raise ValueError(f"{caller}: no array field {name!r}")
        setattr(msg, name, _as_list(name, value, shape))
    return msg


def fill_command(cmd: robot_command_t, servo_type: Any = None, **arrays: Any) -> robot_command_t:
    """Set fields of ``cmd`` from numpy arrays; returns ``cmd``.

    ``servo_type``: one code for all joints or (12,) codes. Keywords:
    ``q_d qd_d ff_d k b tau_d tau_min tau_max`` (12,), ``force_gain``
    (4, 3, 3) [leg][joint][force component], ``f_d`` (4, 3). A wrong name or
    shape raises ValueError.
    """
    if servo_type is not None:
        if np.ndim(servo_type) == 0:  # the common case, without broadcast_to's cost
            cmd.servo_type = [int(np.int8(servo_type))] * NUM_JOINTS
        else:
            codes = np.broadcast_to(np.asarray(servo_type, dtype=np.int8), (NUM_JOINTS,))
            cmd.servo_type = codes.tolist()
    return _fill(cmd, _COMMAND_SHAPES, "fill_command", arrays)


@dataclass(frozen=True)
class HeightGrid:
    """A heightmap_t as numpy, laid out as the planner's ``HeightMap`` wants it.

    ``origin`` (2,) [m]: x, y of cell (0, 0) in W; ``resolution`` [m]: cell
    size; ``heights`` (ny, nx) [m]: ground height z in W, row i along y,
    column j along x, cell (i, j) at ``origin + (j, i) * resolution``.
    """

    origin: np.ndarray
    resolution: float
    heights: np.ndarray


def height_grid_from_message(msg: heightmap_t) -> HeightGrid | None:
    """The :class:`HeightGrid` of a (validated) heightmap_t; None if under 2 x 2 cells.

    The message holds ``height[i][j]`` with i along x (nx rows); the grid
    wants ``heights[i, j]`` with i along y, shape (ny, nx): a transpose. A
    grid too small to interpolate carries no terrain, like no map at all.
    """
    if msg.nx < 2 or msg.ny < 2:
        return None
    heights = np.asarray(msg.height, dtype=float).reshape(msg.nx, msg.ny).T
    return HeightGrid(np.array([msg.x0, msg.y0]), float(msg.resolution), heights)
