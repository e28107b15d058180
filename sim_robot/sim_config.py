"""Typed configuration of the simulated robot (``config/sim.yaml``).

Loaded strictly by :func:`lddaemon.core.config.load` (``config.load(SimConfig, "sim")``):
an unknown or missing key is an error naming the file and key. Times are in
seconds, angles in radians, forces in N, torques in N m unless a suffix says
otherwise.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Literal

from lddaemon.core import protocol


def _check(cond: bool, name: str, value: object, what: str) -> None:
    if not cond:
        raise ValueError(f"{name} = {value!r}: {what}")


def _within_protocol(obj: object, name: str, bound: float) -> None:
    """A sensor range in (0, bound]: a reading beyond the host's plausibility bound
    (lddaemon.core.protocol) would have the whole state dropped."""
    v = getattr(obj, name)
    _check(0.0 < v <= bound, name, v, f"must be in (0, {bound}] (the host refuses readings beyond)")


def _nonneg(obj: object, *names: str) -> None:
    for name in names:
        v = getattr(obj, name)
        _check(v >= 0.0, name, v, "must be >= 0")


@dataclass(frozen=True)
class PhysicsConfig:
    """MuJoCo options. ``timestep = 1 / (servo_rate_hz * substeps)``."""

    substeps: int  # physics steps per servo tick (torque held over them)
    cone: Literal["elliptic", "pyramidal"]
    impratio: float  # friction-to-normal impedance ratio (elliptic cones)
    friction: tuple[float, float, float]  # sliding, torsional [m], rolling [m]
    foot_condim: int  # 3 (sliding only) or 6 (+ torsional and rolling)
    solref: tuple[float, float]  # contact time constant [s], damping ratio
    solimp: tuple[float, float, float]  # dmin, dmax, width [m]
    iterations: int
    ls_iterations: int
    tolerance: float

    def __post_init__(self):
        _check(self.substeps >= 1, "substeps", self.substeps, "must be >= 1")
        _check(
            self.foot_condim in (1, 3, 4, 6),
            "foot_condim",
            self.foot_condim,
            "must be 1, 3, 4 or 6",
        )
        _check(self.impratio >= 1.0, "impratio", self.impratio, "must be >= 1")
        _check(all(f >= 0 for f in self.friction), "friction", self.friction, "must be >= 0")
        _check(self.solref[0] > 0 and self.solref[1] > 0, "solref", self.solref, "must be > 0")
        _check(
            0 < self.solimp[0] <= self.solimp[1] < 1,
            "solimp",
            self.solimp,
            "need 0 < dmin <= dmax < 1",
        )


@dataclass(frozen=True)
class LinkDirection:
    """One direction of the wireless link."""

    latency: float  # fixed one-way delay [s]
    jitter: float  # extra delay, uniform in [0, jitter] [s] (may reorder packets)
    loss: float  # probability a packet is lost, 0..1

    def __post_init__(self):
        _nonneg(self, "latency", "jitter")
        _check(0.0 <= self.loss < 1.0, "loss", self.loss, "must be in [0, 1)")


@dataclass(frozen=True)
class LinkConfig:
    to_robot: LinkDirection  # robot_command_t, host -> robot
    to_host: LinkDirection  # robot_state_t, robot -> host


@dataclass(frozen=True)
class FrozenConfig:
    """Watchdog hold: PD to the angles at the moment of freezing."""

    k: float  # [N m/rad]
    b: float  # [N m s/rad]

    def __post_init__(self):
        _nonneg(self, "k", "b")


@dataclass(frozen=True)
class JointSensorConfig:
    resolution: float  # encoder quantum [rad]
    q_noise: float  # std of angle noise [rad], before quantisation
    qd_noise: float  # std of velocity noise [rad/s]

    def __post_init__(self):
        _nonneg(self, "resolution", "q_noise", "qd_noise")


@dataclass(frozen=True)
class ImuConfig:
    quat_noise: float  # std of orientation error per axis [rad]
    gyro_noise: float  # [rad/s] std
    gyro_bias: float  # std of the constant per-axis bias drawn at start [rad/s]
    acc_noise: float  # [m/s^2] std
    acc_bias: float  # [m/s^2] std of the constant bias
    gyro_range: float  # [rad/s] per axis: the reading saturates there
    acc_range: float  # [m/s^2] per axis

    def __post_init__(self):
        _nonneg(self, "quat_noise", "gyro_noise", "gyro_bias", "acc_noise", "acc_bias")
        _within_protocol(self, "gyro_range", protocol.GYRO_MAX)
        _within_protocol(self, "acc_range", protocol.ACC_MAX)


@dataclass(frozen=True)
class FootForceConfig:
    noise: float  # [N] std per component
    bias: float  # [N] std of the constant per-component bias
    range: float  # [N] per component: the load cell saturates there

    def __post_init__(self):
        _nonneg(self, "noise", "bias")
        _within_protocol(self, "range", protocol.FOOT_FORCE_MAX)


@dataclass(frozen=True)
class SensorConfig:
    joints: JointSensorConfig
    imu: ImuConfig
    foot_force: FootForceConfig


@dataclass(frozen=True)
class ViconConfig:
    rate_hz: float  # camera frame rate (100, or 120)
    latency: float  # capture -> arrival at the host [s]
    pos_noise: float  # [m] std per axis
    rot_noise: float  # [rad] std per axis
    dropout: float  # probability a body is not seen in a frame (its age grows)

    def __post_init__(self):
        _check(self.rate_hz > 0, "rate_hz", self.rate_hz, "must be > 0")
        _nonneg(self, "latency", "pos_noise", "rot_noise")
        _check(0.0 <= self.dropout < 1.0, "dropout", self.dropout, "must be in [0, 1)")


@dataclass(frozen=True)
class BatteryConfig:
    """Open-circuit voltage falls linearly; the load current sags it further."""

    v_full: float  # [V] at start
    v_min: float  # [V] UNDERVOLTAGE below this
    drain_rate: float  # [V/s] fall of the open-circuit voltage
    r_internal: float  # [ohm]
    idle_current: float  # [A] electronics
    current_per_nm2: float  # [A/(N m)^2] copper-loss model of the motor current

    def __post_init__(self):
        _nonneg(self, "drain_rate", "r_internal", "idle_current", "current_per_nm2")
        _check(self.v_full > self.v_min > 0, "v_min", self.v_min, "need v_full > v_min > 0")


@dataclass(frozen=True)
class InitialConfig:
    """The posture the robot is set down in at reset (front left leg; the others mirrored).

    Where every simulated run starts, feet touching the terrain, joints LIMP; it
    is the world's, not the controller's: the daemon's stance is
    config/planner.yaml's (``trunk_height``, ``stance_length``, ``stance_width``)
    and its stand-up moves there from whatever it measures
    (tests/test_shared_parameters.py states how the two relate). Hind legs use
    ``-hip_ry``/``-knee_ry`` (knees point towards each other), right legs ``-hip_rx``.
    """

    hip_rx: float
    hip_ry: float
    knee_ry: float


def push_duration_problem(duration: float, servo_rate_hz: float) -> str | None:
    """Why ``duration`` [s] cannot be a push's (None if it can): it must be a whole number of
    servo periods, at least one."""
    ticks = duration * servo_rate_hz
    if abs(ticks - round(ticks)) < 1e-6 and round(ticks) >= 1:
        return None
    return f"must be a whole number of servo periods ({1e3 / servo_rate_hz:g} ms)"


@dataclass(frozen=True)
class PushConfig:
    """A push: a constant force on the trunk at its centre of mass, in W, for ``duration``.

    It starts at the first servo tick at or after ``at``: the simulated time [s] with
    ``trigger: time``, or the trunk's horizontal distance [m] (truth, in W) from where the
    robot was set down with ``trigger: distance`` (a push mid-walk, wherever the walk
    is then). The force is ``impulse_W / duration``; ``duration`` must be a whole number
    of servo periods (checked in :class:`SimConfig`), so the impulse is delivered exactly.
    The daemon is told nothing: the push is felt only through the robot's sensors.
    """

    trigger: Literal["time", "distance"]
    at: float  # [s] simulated time, or [m] trunk distance from its reset position
    impulse_W: tuple[float, float, float]  # [N s] in W
    duration: float  # [s]

    def __post_init__(self):
        _check(math.isfinite(self.at) and self.at >= 0.0, "at", self.at, "must be >= 0")
        _check(all(math.isfinite(j) for j in self.impulse_W), "impulse_W", self.impulse_W,
               "must be finite")
        _check(math.isfinite(self.duration) and self.duration > 0.0, "duration", self.duration,
               "must be > 0")

    @property
    def force_W(self) -> tuple[float, float, float]:
        """[N] in W, held over ``duration``."""
        fx, fy, fz = self.impulse_W
        return (fx / self.duration, fy / self.duration, fz / self.duration)


@dataclass(frozen=True)
class SimConfig:
    servo_rate_hz: float  # on-board servo rate (400 Hz)
    host_period: float  # host control period (0.01 s); one state per period
    watchdog_timeout: float  # [s] no fresh command for this long -> FROZEN
    motion_limit_margin: float  # [rad] AT_MOTION_LIMIT within this of a joint limit
    lockstep_resend: float  # [s wall] lockstep: resend the state if no command came
    truth_rate_hz: float  # SIM_TRUTH rate
    heightmap_period: float  # [s] heightmap republish period (perceived terrain only)
    cpu_temperature: float  # [deg C] reported constant
    physics: PhysicsConfig
    link: LinkConfig
    frozen: FrozenConfig
    sensors: SensorConfig
    vicon: ViconConfig
    battery: BatteryConfig
    initial: InitialConfig
    pushes: tuple[PushConfig, ...] = ()  # external pushes on the trunk (none by default)

    def __post_init__(self):
        _check(self.servo_rate_hz > 0, "servo_rate_hz", self.servo_rate_hz, "must be > 0")
        ticks = self.host_period * self.servo_rate_hz
        _check(
            abs(ticks - round(ticks)) < 1e-9 and round(ticks) >= 1,
            "host_period",
            self.host_period,
            "must be a whole number of servo periods",
        )
        _check(self.watchdog_timeout > 0, "watchdog_timeout", self.watchdog_timeout, "must be > 0")
        _check(self.lockstep_resend > 0, "lockstep_resend", self.lockstep_resend, "must be > 0")
        _check(self.truth_rate_hz > 0, "truth_rate_hz", self.truth_rate_hz, "must be > 0")
        _check(self.heightmap_period > 0, "heightmap_period", self.heightmap_period, "must be > 0")
        _nonneg(self, "motion_limit_margin")
        for i, push in enumerate(self.pushes):
            problem = push_duration_problem(push.duration, self.servo_rate_hz)
            _check(problem is None, f"pushes[{i}].duration", push.duration, str(problem))

    @property
    def servo_period(self) -> float:
        return 1.0 / self.servo_rate_hz

    @property
    def timestep(self) -> float:
        return self.servo_period / self.physics.substeps

    @property
    def ticks_per_host_period(self) -> int:
        return round(self.host_period * self.servo_rate_hz)
