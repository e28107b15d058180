"""The robot's wire messages: LCM structs <-> the simulator's numpy world.

Only the robot's own messages (lcmtypes/robot_command_t, robot_state_t,
mocap_t, heightmap_t) plus the simulator-only sim_truth_t and sim_push_t. Arrays are API
order on both sides (lddaemon.core.robot), so no reordering happens here.
"""

from __future__ import annotations

import numpy as np
from ldlcm import heightmap_t, mocap_t, robot_command_t, robot_state_t, sim_push_t, sim_truth_t

from lddaemon.core.robot import NUM_LEGS

from .sensors import ViconFrame
from .servo import ServoCommand
from .sim import SimRobot
from .sim_config import push_duration_problem

# Bounds of an operator's push (SIM_PUSH): beyond them a message is a mistake, refused.
MAX_PUSH_S = 1.0  # [s]
MAX_PUSH_IMPULSE_N_S = 20.0  # [N s] per axis: 7 m/s on the 2.75 kg robot, over anything it survives


def command_from_msg(msg: robot_command_t) -> ServoCommand:
    """A decoded robot_command_t as a :class:`ServoCommand` (API order).

    The eight (12,) float fields become rows of one (8, 12) array (one numpy
    conversion instead of eight); the command owns it.
    """
    rows = np.array(
        [msg.q_d, msg.qd_d, msg.ff_d, msg.k, msg.b, msg.tau_d, msg.tau_min, msg.tau_max], float
    )
    return ServoCommand(
        servo_type=np.array(msg.servo_type, np.int8),
        q_d=rows[0],
        qd_d=rows[1],
        ff_d=rows[2],
        k=rows[3],
        b=rows[4],
        tau_d=rows[5],
        tau_min=rows[6],
        tau_max=rows[7],
        leg_mode=np.array(msg.leg_mode, np.int8),
        force_gain=np.array(msg.force_gain, float).reshape(NUM_LEGS, 3, 3),
        f_d=np.array(msg.f_d, float).reshape(NUM_LEGS, 3),
        reenable=bool(msg.reenable),
        seq=int(msg.seq),
        utime=int(msg.utime),
        session=int(msg.session),
    )


def command_to_msg(
    cmd: ServoCommand, seq: int, utime: int, state_seq: int = -1, state_utime: int = -1
) -> robot_command_t:
    """Inverse of :func:`command_from_msg` (used by tests and the benchmark client)."""
    m = robot_command_t()
    m.utime, m.seq, m.state_seq, m.state_utime = utime, seq, state_seq, state_utime
    m.session = cmd.session
    m.reenable = int(cmd.reenable)
    m.servo_type = [int(x) for x in cmd.servo_type]
    for name in ("q_d", "qd_d", "ff_d", "k", "b", "tau_d", "tau_min", "tau_max"):
        setattr(m, name, [float(x) for x in getattr(cmd, name)])
    m.leg_mode = [int(x) for x in cmd.leg_mode]
    m.force_gain = np.asarray(cmd.force_gain, float).tolist()
    m.f_d = np.asarray(cmd.f_d, float).tolist()
    return m


def state_msg(
    sim: SimRobot,
    seq: int,
    status_extra: int,
    skipped_cycles: int,
    queued_packets: int,
    cpu_temperature: float,
    out: robot_state_t | None = None,
    boot_id: int = 0,
    commands_received: int = 0,
) -> robot_state_t:
    """robot_state_t of the robot now (sensor sample of the latest tick).

    ``status_extra`` adds flags the runner owns (none today; KILLSWITCH would be one).
    ``out``: a message to fill (reused by the runner: it encodes at once), else a new one.
    ``boot_id``: this robot's (the runner's, chosen at its start); ``commands_received``:
    the commands the link has delivered since start (the runner counts them).
    """
    servo = sim.servo
    m = robot_state_t() if out is None else out
    m.utime = sim.utime
    m.seq = seq
    m.command_seq = servo.applied_seq
    m.command_utime = servo.applied_utime
    m.boot_id = boot_id
    m.session = 0 if servo.session is None else servo.session
    sim.battery.update(sim.t, servo.tau)
    status = robot_state_t.CALIBRATED | status_extra
    if servo.frozen:
        status |= robot_state_t.FROZEN
    if servo.watchdog_tripped:
        status |= robot_state_t.WATCHDOG
    if servo.refused:
        status |= robot_state_t.COMMAND_REFUSED
    if sim.battery.undervoltage:
        status |= robot_state_t.UNDERVOLTAGE
    m.status = status
    m.joint_flags = servo.joint_flags(sim.q_meas)
    m.skipped_cycles = skipped_cycles
    m.commands_received = commands_received
    m.late_packets = servo.late_packets
    m.foreign_commands = servo.foreign_commands
    m.seq_jumps = servo.seq_jumps
    m.queued_packets = queued_packets
    m.battery_voltage = sim.battery.voltage
    m.battery_current = sim.battery.current
    m.cpu_temperature = cpu_temperature
    m.imu_quat, m.imu_gyro, m.imu_acc = sim.imu_sample()
    m.q = sim.q_meas.tolist()
    m.qd = sim.qd_meas.tolist()
    m.tau = servo.tau.tolist()
    c = servo.command
    m.q_d, m.qd_d, m.ff_d = c.q_d.tolist(), c.qd_d.tolist(), c.ff_d.tolist()
    m.foot_force = sim.sample_foot_force().tolist()
    m.proximity = sim.proximity()
    return m


def mocap_msg(
    frame: ViconFrame,
    seq: int,
    arrival_utime: int,
    capture_utime: int,
    out: mocap_t | None = None,
) -> mocap_t:
    """mocap_t of one VICON frame (no markers, no terrain boards); ``out``: a message to fill."""
    m = mocap_t() if out is None else out
    m.utime, m.seq, m.frame_number, m.capture_utime = (
        arrival_utime,
        seq,
        frame.frame_number,
        capture_utime,
    )
    m.trunk_pos, m.trunk_quat, m.trunk_age = (
        frame.trunk_pos.tolist(),
        frame.trunk_quat.tolist(),
        frame.trunk_age,
    )
    m.upper_leg_pos, m.upper_leg_quat = frame.upper_pos.tolist(), frame.upper_quat.tolist()
    m.upper_leg_age = frame.upper_age.tolist()
    m.lower_leg_pos, m.lower_leg_quat = frame.lower_pos.tolist(), frame.lower_quat.tolist()
    m.lower_leg_age = frame.lower_age.tolist()
    m.num_markers, m.marker_pos, m.marker_age = 0, [], []
    m.num_boards, m.board_id, m.board_pos, m.board_quat, m.board_age = 0, [], [], [], []
    return m


def truth_msg(sim: SimRobot, seq: int, out: sim_truth_t | None = None) -> sim_truth_t:
    """sim_truth_t of the robot now; ``out``: a message to fill."""
    m = sim_truth_t() if out is None else out
    m.utime, m.seq = sim.utime, seq
    m.qpos = sim.qpos_api().tolist()
    m.qvel = sim.qvel_api().tolist()
    m.p_WF = sim.data.xpos[sim.foot_body].tolist()
    m.contact_force_W, m.foot_contact, fallen = sim.contact_truth()
    m.fallen = int(fallen)
    m.frozen = int(sim.servo.frozen)
    return m


def heightmap_msg(
    x0: float, y0: float, resolution: float, heights: np.ndarray, seq: int, utime: int
) -> heightmap_t:
    m = heightmap_t()
    m.utime, m.seq = utime, seq
    m.nx, m.ny = heights.shape
    m.x0, m.y0, m.resolution = x0, y0, resolution
    m.height = heights.astype(np.float32).tolist()
    return m


def push_msg(impulse_W, duration: float, seq: int, utime: int) -> sim_push_t:
    """A sim_push_t: ``impulse_W`` (3,) [N s] in W over ``duration`` [s], sent at ``utime`` [us]."""
    m = sim_push_t()
    m.utime, m.seq = int(utime), int(seq)
    m.impulse_W = [float(j) for j in impulse_W]
    m.duration = float(duration)
    return m


def push_refusal(msg: sim_push_t, servo_rate_hz: float) -> str | None:
    """Why the simulator refuses an operator's push (None: it takes it). Non-finite numbers
    never get here (the transport drops them)."""
    if not 0.0 < msg.duration <= MAX_PUSH_S:
        return f"duration {msg.duration} s: must be in (0, {MAX_PUSH_S}]"
    problem = push_duration_problem(msg.duration, servo_rate_hz)
    if problem is not None:
        return f"duration {msg.duration} s: {problem}"
    if max(abs(j) for j in msg.impulse_W) > MAX_PUSH_IMPULSE_N_S:
        return f"impulse_W {list(msg.impulse_W)} N s: beyond +-{MAX_PUSH_IMPULSE_N_S} per axis"
    return None
