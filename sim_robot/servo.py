"""The on-board servo of LittleDog: pure numpy, no MuJoCo, no LCM, no clock.

All joint arrays are (12,) in LittleDog API order (lddaemon.robot); leg arrays
(4, ...) in leg order FL, FR, HL, HR. Torques [N m], angles [rad].

Servo law per joint, run at 400 Hz with the freshest sensor readings:

* LIMP:   tau = 0
* PD:     tau = k (q_d - q) + b (qd_d - qd) + ff_d
          + [force_gain[leg] @ (f_meas[leg] - f_d[leg])]_joint
          (the force term only for a leg whose three joints are all PD;
          error = MEASURED MINUS DESIRED, lcmtypes/robot_command_t.lcm)
* TORQUE: tau = tau_d

then the user limits ``clip(tau, tau_min, tau_max)`` (flag USER_LIMIT), then
the motor limit ``clip(tau, -torque_limit, +torque_limit)`` (flag
TORQUE_SATURATED). A flag is set when its clip changed the torque.

:class:`Servo` adds the robot-side command checks and the watchdog.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from lddaemon.robot import NUM_JOINTS, NUM_LEGS

LIMP, PD, TORQUE = 0, 1, 2  # robot_command_t servo types
INDEPENDENT, CARTESIAN = 0, 1  # robot_command_t leg modes
TORQUE_SATURATED, USER_LIMIT, AT_MOTION_LIMIT = 1, 2, 4  # robot_state_t joint flags
DEFAULT_TAU_LIMIT = 1000.0  # [N m] protocol default user limit


@dataclass
class ServoCommand:
    """One host command in API order (the fields of robot_command_t)."""

    servo_type: np.ndarray = field(default_factory=lambda: np.zeros(NUM_JOINTS, np.int8))
    q_d: np.ndarray = field(default_factory=lambda: np.zeros(NUM_JOINTS))
    qd_d: np.ndarray = field(default_factory=lambda: np.zeros(NUM_JOINTS))
    ff_d: np.ndarray = field(default_factory=lambda: np.zeros(NUM_JOINTS))
    k: np.ndarray = field(default_factory=lambda: np.zeros(NUM_JOINTS))
    b: np.ndarray = field(default_factory=lambda: np.zeros(NUM_JOINTS))
    tau_d: np.ndarray = field(default_factory=lambda: np.zeros(NUM_JOINTS))
    tau_min: np.ndarray = field(default_factory=lambda: np.full(NUM_JOINTS, -DEFAULT_TAU_LIMIT))
    tau_max: np.ndarray = field(default_factory=lambda: np.full(NUM_JOINTS, DEFAULT_TAU_LIMIT))
    leg_mode: np.ndarray = field(default_factory=lambda: np.zeros(NUM_LEGS, np.int8))
    force_gain: np.ndarray = field(default_factory=lambda: np.zeros((NUM_LEGS, 3, 3)))
    f_d: np.ndarray = field(default_factory=lambda: np.zeros((NUM_LEGS, 3)))
    reenable: bool = False
    seq: int = -1
    utime: int = -1


def pd_hold(q_hold: np.ndarray, k: float, b: float) -> ServoCommand:
    """PD on every joint to ``q_hold`` with zero velocity and feedforward."""
    return ServoCommand(
        servo_type=np.full(NUM_JOINTS, PD, np.int8),
        q_d=np.array(q_hold, float),
        k=np.full(NUM_JOINTS, float(k)),
        b=np.full(NUM_JOINTS, float(b)),
    )


def check_command(cmd: ServoCommand) -> str | None:
    """Why the robot refuses ``cmd`` (None: accepted). Checks of the real robot:
    a negative gain, tau_min > tau_max, a CARTESIAN leg, an unknown servo type."""
    if np.any(cmd.k < 0) or np.any(cmd.b < 0):
        return "negative gain"
    if np.any(cmd.tau_min > cmd.tau_max):
        return "tau_min > tau_max"
    if np.any(cmd.leg_mode != INDEPENDENT):
        return "CARTESIAN leg mode not supported"
    if np.any((cmd.servo_type < LIMP) | (cmd.servo_type > TORQUE)):
        return "unknown servo type"
    return None


class CompiledCommand:
    """A :class:`ServoCommand` prepared once for the 400 Hz servo law.

    Masks and effective limits are computed when the command arrives (100 Hz)
    so that each servo tick is a handful of in-place numpy operations.
    """

    def __init__(self, cmd: ServoCommand):
        self.cmd = cmd
        st = np.asarray(cmd.servo_type)
        self.pd = (st == PD).astype(float)
        self.limp = st == LIMP
        self.open_loop = np.where(st == TORQUE, cmd.tau_d, 0.0)  # TORQUE joints' set point
        self.q_d, self.qd_d, self.ff_d = (
            np.asarray(a, float) for a in (cmd.q_d, cmd.qd_d, cmd.ff_d)
        )
        self.k, self.b = np.asarray(cmd.k, float), np.asarray(cmd.b, float)
        # a LIMP joint ignores (and resets) its user limits: its zero torque is never clipped
        self.tau_min = np.where(self.limp, -DEFAULT_TAU_LIMIT, cmd.tau_min)
        self.tau_max = np.where(self.limp, DEFAULT_TAU_LIMIT, cmd.tau_max)
        leg_all_pd = (st == PD).reshape(NUM_LEGS, 3).all(axis=1)
        gains = np.asarray(cmd.force_gain, float) * leg_all_pd[:, None, None]
        self.force_gain = gains if gains.any() else None  # None: no force control
        self.f_d = np.asarray(cmd.f_d, float)
        self._e = np.zeros(NUM_JOINTS)
        self.pre = np.zeros(NUM_JOINTS)  # torque before limits of the last tick
        self.lim = np.zeros(NUM_JOINTS)  # after the user limits


def servo_law(
    cmd: CompiledCommand | ServoCommand,
    q: np.ndarray,
    qd: np.ndarray,
    foot_force: np.ndarray,
    torque_limit: np.ndarray,
    tau_out: np.ndarray,
    flags_out: np.ndarray,
) -> None:
    """Joint torques of the servo law (module docstring) into ``tau_out``.

    q, qd (12,) measured joint state; foot_force (4, 3) measured force of the
    ground on each foot in its lower-leg frame [N]; torque_limit (12,) motor
    limit [N m]. ``flags_out`` (12,) int8 gets TORQUE_SATURATED / USER_LIMIT
    (AT_MOTION_LIMIT depends on the angle only: :func:`motion_limit_flags`).
    """
    c = cmd if isinstance(cmd, CompiledCommand) else CompiledCommand(cmd)
    servo_torque(c, q, qd, foot_force, torque_limit, tau_out)
    flags_out[:] = torque_flags(c, tau_out)


def servo_torque(
    c: CompiledCommand,
    q: np.ndarray,
    qd: np.ndarray,
    foot_force: np.ndarray,
    torque_limit: np.ndarray,
    tau_out: np.ndarray,
) -> None:
    """The 400 Hz fast path of :func:`servo_law`: torque only, no allocation
    without force control. ``c.pre`` keeps the torque before any limit and
    ``c.lim`` after the user limits, for :func:`torque_flags`."""
    e, pre, lim = c._e, c.pre, c.lim
    np.subtract(c.q_d, q, out=e)
    np.multiply(c.k, e, out=pre)
    np.subtract(c.qd_d, qd, out=e)
    e *= c.b
    pre += e
    pre += c.ff_d
    if c.force_gain is not None:
        pre += np.einsum("lij,lj->li", c.force_gain, foot_force - c.f_d).reshape(NUM_JOINTS)
    pre *= c.pd
    pre += c.open_loop
    np.maximum(pre, c.tau_min, out=lim)
    np.minimum(lim, c.tau_max, out=lim)
    np.maximum(lim, -torque_limit, out=tau_out)
    np.minimum(tau_out, torque_limit, out=tau_out)


def torque_flags(c: CompiledCommand, tau: np.ndarray) -> np.ndarray:
    """(12,) int8 USER_LIMIT / TORQUE_SATURATED of the last :func:`servo_torque` call."""
    return (
        np.where(c.lim != c.pre, USER_LIMIT, 0) | np.where(tau != c.lim, TORQUE_SATURATED, 0)
    ).astype(np.int8)


def motion_limit_flags(
    q: np.ndarray, q_min: np.ndarray, q_max: np.ndarray, margin: float
) -> np.ndarray:
    """AT_MOTION_LIMIT (12,) int8 where q is within ``margin`` of a joint limit."""
    return np.where((q <= q_min + margin) | (q >= q_max - margin), AT_MOTION_LIMIT, 0).astype(
        np.int8
    )


class Servo:
    """Robot-side command handling, watchdog and servo law.

    States: INITIAL (no command yet: all joints LIMP, watchdog not armed),
    RUNNING (the newest accepted command is held between host updates),
    FROZEN (watchdog: PD hold to the angles at the moment of freezing with
    gains ``frozen_k``/``frozen_b``, zero velocity, feedforward and force
    gains, default user limits; left only by an accepted command with
    ``reenable``). The WATCHDOG flag latches at the first freeze.

    Times ``t`` are robot-clock seconds (simulated time).
    """

    INITIAL, RUNNING, FROZEN = "initial", "running", "frozen"

    def __init__(
        self,
        torque_limit: np.ndarray,
        q_min: np.ndarray,
        q_max: np.ndarray,
        watchdog_timeout: float,
        frozen_k: float,
        frozen_b: float,
        motion_limit_margin: float,
    ):
        self.torque_limit = np.asarray(torque_limit, float)
        self.q_min, self.q_max = np.asarray(q_min, float), np.asarray(q_max, float)
        self.watchdog_timeout = watchdog_timeout
        self.frozen_k, self.frozen_b = frozen_k, frozen_b
        self.motion_limit_margin = motion_limit_margin
        self.reset()

    def reset(self) -> None:
        self.mode = self.INITIAL
        self._set(ServoCommand())  # all LIMP
        self.last_command_time = -np.inf  # robot time of the last accepted command [s]
        self.applied_seq = -1  # seq/utime of the last accepted command
        self.applied_utime = -1
        self.watchdog_tripped = False  # latches (WATCHDOG flag)
        self.refused = False  # COMMAND_REFUSED: the last command was refused
        self.refuse_reason: str | None = None
        self.late_packets = 0
        self.freezes = 0
        self.frozen_at = np.nan
        self.tau = np.zeros(NUM_JOINTS)

    def _set(self, cmd: ServoCommand) -> None:
        self.command = cmd
        self.compiled = CompiledCommand(cmd)

    @property
    def frozen(self) -> bool:
        return self.mode == self.FROZEN

    def receive(self, cmd: ServoCommand, t: float) -> bool:
        """A command arrives at robot time ``t``; True if it is now in force."""
        if cmd.seq >= 0 and cmd.seq <= self.applied_seq:
            self.late_packets += 1  # overtaken by a newer command on the link
            return False
        reason = check_command(cmd)
        if reason is not None:
            self.refused, self.refuse_reason = True, reason
            return False
        self.refused, self.refuse_reason = False, None
        if self.mode == self.FROZEN and not cmd.reenable:
            return False  # FROZEN ignores set points until the host re-enables
        self.mode = self.RUNNING
        self._set(cmd)
        self.last_command_time = t
        self.applied_seq, self.applied_utime = cmd.seq, cmd.utime
        return True

    def check_watchdog(self, t: float, q: np.ndarray) -> None:
        """Freeze if RUNNING and no command was accepted for more than the timeout."""
        if self.mode == self.RUNNING and t - self.last_command_time > self.watchdog_timeout + 1e-9:
            self.mode = self.FROZEN
            self.watchdog_tripped = True
            self.freezes += 1
            self.frozen_at = t
            self._set(pd_hold(q, self.frozen_k, self.frozen_b))

    def update(self, t: float, q: np.ndarray, qd: np.ndarray, foot_force: np.ndarray) -> np.ndarray:
        """One servo tick at robot time ``t``: watchdog, then the servo law.

        Returns the (12,) motor torque (also in ``self.tau``); :meth:`joint_flags`
        gives the flags of this tick.
        """
        self.check_watchdog(t, q)
        servo_torque(self.compiled, q, qd, foot_force, self.torque_limit, self.tau)
        return self.tau

    @property
    def needs_foot_force(self) -> bool:
        """True if the command in force uses the foot force sensors (force control)."""
        return self.compiled.force_gain is not None

    def joint_flags(self, q: np.ndarray) -> np.ndarray:
        """(12,) int8 joint flags of the last tick plus AT_MOTION_LIMIT at angles ``q``."""
        return torque_flags(self.compiled, self.tau) | motion_limit_flags(
            q, self.q_min, self.q_max, self.motion_limit_margin
        )
