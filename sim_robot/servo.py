"""The on-board servo of LittleDog: pure numpy, no MuJoCo, no LCM, no clock.

All joint arrays are (12,) in LittleDog API order (lddaemon.core.robot); leg arrays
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

:class:`Servo` adds the robot-side command check (the kernel's
:func:`lddaemon.core.protocol.command_refusal`) and the watchdog.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

# The wire's codes and rules come from the kernel (lddaemon.core.protocol); re-exported here
# (LIMP, PD, ... are part of this module's interface for its tests and tools).
from lddaemon.core.protocol import (  # noqa: F401
    AT_MOTION_LIMIT,
    CARTESIAN,
    FOREIGN,
    INDEPENDENT,
    LATE,
    LIMP,
    PD,
    SEQ_JUMP,
    TAU_LIMIT_DEFAULT,
    TORQUE,
    TORQUE_SATURATED,
    USER_LIMIT,
    command_admission,
    command_refusal,
)
from lddaemon.core.robot import NUM_JOINTS, NUM_LEGS

_DEFAULT_TAU_MIN = np.full(NUM_JOINTS, -TAU_LIMIT_DEFAULT)
_DEFAULT_TAU_MAX = np.full(NUM_JOINTS, TAU_LIMIT_DEFAULT)
_ALL_PD = np.full(NUM_JOINTS, PD, np.int8)
_ALL_PD_BYTES = _ALL_PD.tobytes()
_NO_FORCE_GAIN_BYTES = np.zeros((NUM_LEGS, 3, 3)).tobytes()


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
    tau_min: np.ndarray = field(default_factory=lambda: _DEFAULT_TAU_MIN.copy())
    tau_max: np.ndarray = field(default_factory=lambda: _DEFAULT_TAU_MAX.copy())
    leg_mode: np.ndarray = field(default_factory=lambda: np.zeros(NUM_LEGS, np.int8))
    force_gain: np.ndarray = field(default_factory=lambda: np.zeros((NUM_LEGS, 3, 3)))
    f_d: np.ndarray = field(default_factory=lambda: np.zeros((NUM_LEGS, 3)))
    reenable: bool = False
    seq: int = -1
    utime: int = -1
    session: int = 0


def pd_hold(q_hold: np.ndarray, k: float, b: float) -> ServoCommand:
    """PD on every joint to ``q_hold`` with zero velocity and feedforward."""
    gains = np.empty((2, NUM_JOINTS))
    gains[0], gains[1] = k, b
    return ServoCommand(
        servo_type=_ALL_PD.copy(), q_d=np.array(q_hold, float), k=gains[0], b=gains[1]
    )


# The measured sample the servo law reads, one vector so that the law is one
# matrix product: x = [q (12) | qd (12) | foot force (4 x 3, leg-major) | 1].
X_Q, X_QD, X_F, X_ONE = slice(0, 12), slice(12, 24), slice(24, 36), 36
SAMPLE_SIZE = 37


_DIAG = np.arange(NUM_JOINTS)
# flat indices into A (12, SAMPLE_SIZE) of the q and qd diagonals
_KB_FLAT = np.concatenate(
    [_DIAG * SAMPLE_SIZE + X_Q.start + _DIAG, _DIAG * SAMPLE_SIZE + X_QD.start + _DIAG]
)
# A[_FG_ROWS, _FG_COLS] = force_gain (leg, joint, axis) flattened: leg blocks on the diagonal
_FG_LEG, _FG_J, _FG_AX = np.indices((NUM_LEGS, 3, 3)).reshape(3, -1)
_FG_ROWS = 3 * _FG_LEG + _FG_J
_FG_COLS = X_F.start + 3 * _FG_LEG + _FG_AX


def new_sample() -> np.ndarray:
    """A zeroed sample vector x (SAMPLE_SIZE,) with its constant 1."""
    x = np.zeros(SAMPLE_SIZE)
    x[X_ONE] = 1.0
    return x


class CompiledCommand:
    """A :class:`ServoCommand` prepared once (100 Hz) for the 400 Hz servo law.

    For one command the law before the limits is affine in the sample x
    (:data:`SAMPLE_SIZE`): ``pre = A @ x`` with, per PD joint i,
    ``A[i, q_i] = -k_i``, ``A[i, qd_i] = -b_i``, the leg's force-gain row on
    its foot force, and the constant ``k q_d + b qd_d + ff_d - force_gain f_d``;
    a TORQUE joint's row is the constant tau_d, a LIMP joint's row is zero.
    The two clips (user limits, then the motor limit) are one clip to
    ``[clip(tau_min, -L, L), clip(tau_max, -L, L)]`` (identical result for
    tau_min <= tau_max). So a servo tick is one matrix-vector product and two
    in-place ufuncs. Compared with evaluating the law term by term the
    torque differs only by rounding (k q_d - k q vs k (q_d - q), ~1e-15 N m).
    """

    def __init__(self, cmd: ServoCommand, torque_limit: np.ndarray):
        self.cmd = cmd
        st = np.asarray(cmd.servo_type, np.int8)
        pd = st == PD
        # the usual command, all PD: no masks needed (a bytes compare: numpy's
        # reductions cost ~1 us of overhead on 12 elements)
        all_pd = st.tobytes() == _ALL_PD_BYTES
        kb = np.concatenate((cmd.k, cmd.b))  # PD joints' gains, 0 elsewhere
        if not all_pd:
            kb *= np.concatenate((pd, pd))
        k, b = kb[:NUM_JOINTS], kb[NUM_JOINTS:]
        const = k * cmd.q_d
        const += b * cmd.qd_d
        if all_pd:
            const += cmd.ff_d
            limp = None
        else:
            const += np.where(pd, cmd.ff_d, 0.0)
            const += np.where(st == TORQUE, cmd.tau_d, 0.0)
            limp = st == LIMP
        A = np.zeros((NUM_JOINTS, SAMPLE_SIZE))
        A.reshape(-1)[_KB_FLAT] = np.negative(kb, out=kb)  # -k on q, -b on qd
        gains = np.asarray(cmd.force_gain, float)  # (leg, joint, axis)
        self.uses_force = False  # False: the foot-force columns are zero
        if gains.tobytes() != _NO_FORCE_GAIN_BYTES and gains.any():
            leg_all_pd = pd.reshape(NUM_LEGS, 3).all(axis=1)
            gains = gains * leg_all_pd[:, None, None]
            self.uses_force = bool(gains.any())
            const -= np.einsum("lij,lj->li", gains, cmd.f_d).reshape(NUM_JOINTS)
            A[_FG_ROWS, _FG_COLS] = gains.reshape(-1)
        A[:, X_ONE] = const
        self.A = A
        # user limits (rows tau_min, tau_max); a LIMP joint ignores (and resets) its
        # user limits: its zero torque is never clipped
        user = np.array((cmd.tau_min, cmd.tau_max), float)
        if limp is not None:
            user[:, limp] = ((-TAU_LIMIT_DEFAULT,), (TAU_LIMIT_DEFAULT,))
        self._tau_min_list, self._tau_max_list = user.tolist()  # for the flags
        limit = np.asarray(torque_limit, float)
        self.torque_limit = limit
        np.maximum(user, -limit, out=user)  # clip to the motor limit, without np.clip's overhead
        np.minimum(user, limit, out=user)
        self.lo, self.hi = user
        self.pre = np.zeros(NUM_JOINTS)  # torque before the limits of the last tick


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
    if isinstance(cmd, CompiledCommand) and np.array_equal(cmd.torque_limit, torque_limit):
        c = cmd
    else:
        c = CompiledCommand(cmd.cmd if isinstance(cmd, CompiledCommand) else cmd, torque_limit)
    x = new_sample()
    x[X_Q], x[X_QD], x[X_F] = q, qd, np.asarray(foot_force).reshape(-1)
    servo_torque(c, x, tau_out)
    flags_out[:] = torque_flags(c, tau_out)


def servo_torque(c: CompiledCommand, x: np.ndarray, tau_out: np.ndarray) -> None:
    """The 400 Hz fast path of :func:`servo_law` on the sample ``x`` (SAMPLE_SIZE,):
    torque only, no allocation. ``c.pre`` keeps the torque before the limits,
    for :func:`torque_flags`."""
    np.dot(c.A, x, out=c.pre)
    np.maximum(c.pre, c.lo, out=tau_out)
    np.minimum(tau_out, c.hi, out=tau_out)


def torque_flags(c: CompiledCommand, tau: np.ndarray) -> np.ndarray:
    """(12,) int8 USER_LIMIT / TORQUE_SATURATED of the last :func:`servo_torque` call."""
    return np.array(_flag_list(c, tau.tolist()), np.int8)


def _flag_list(c: CompiledCommand, tau: list, q=None, q_lo=None, q_hi=None) -> list[int]:
    """Joint flags as 12 ints: USER_LIMIT where the user clip changed the torque,
    TORQUE_SATURATED where the motor clip changed the user-clipped torque (the
    law's two stages), and AT_MOTION_LIMIT where q (if given) is at/beyond
    q_lo / q_hi. A plain loop: ~4x cheaper than a dozen numpy calls on 12-vectors."""
    out = []
    rows = zip(c.pre.tolist(), tau, c._tau_min_list, c._tau_max_list, strict=True)
    for i, (p, t, a, b) in enumerate(rows):
        if p < a:
            f, lim = USER_LIMIT, a
        elif p > b:
            f, lim = USER_LIMIT, b
        else:
            f, lim = 0, p
        if t != lim:
            f |= TORQUE_SATURATED
        if q is not None and (q[i] <= q_lo[i] or q[i] >= q_hi[i]):
            f |= AT_MOTION_LIMIT
        out.append(f)
    return out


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
        tau_out: np.ndarray | None = None,
    ):
        """``tau_out``: the (12,) buffer the torque is written to (``self.tau``), e.g. the
        simulator's actuator controls, so that no copy is needed; default a new array."""
        self.torque_limit = np.asarray(torque_limit, float)
        self.q_min, self.q_max = np.asarray(q_min, float), np.asarray(q_max, float)
        self.watchdog_timeout = watchdog_timeout
        self.frozen_k, self.frozen_b = frozen_k, frozen_b
        self.motion_limit_margin = motion_limit_margin
        self._q_lo = (self.q_min + motion_limit_margin).tolist()  # AT_MOTION_LIMIT thresholds
        self._q_hi = (self.q_max - motion_limit_margin).tolist()
        self._timeout = watchdog_timeout + 1e-9
        self._x = new_sample()  # scratch sample for update()
        self.tau = np.zeros(NUM_JOINTS) if tau_out is None else tau_out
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
        self.session: int | None = None  # the host session obeyed (None: none yet)
        self.foreign_commands = 0  # refused: another session
        self.seq_jumps = 0  # refused: seq too far ahead
        self.freezes = 0
        self.frozen_at = np.nan
        self.tau[:] = 0.0

    def _set(self, cmd: ServoCommand) -> None:
        self.command = cmd
        self.compiled = CompiledCommand(cmd, self.torque_limit)

    @property
    def frozen(self) -> bool:
        return self.mode == self.FROZEN

    def receive(self, cmd: ServoCommand, t: float) -> bool:
        """A command arrives at robot time ``t``; True if it is now in force.

        Who may move the robot (the kernel's ``command_admission``, docs/lcm.md): the
        first command binds the robot to its session; afterwards a command of another
        session is refused (``foreign_commands``), one of the session whose seq is not
        newer than the one in force is late (a replay, reordered by the link:
        ``late_packets``), one more than MAX_SEQ_JUMP ahead is refused (``seq_jumps``).
        A ``reenable`` command while FROZEN is a host taking control again, possibly a
        restarted one with a new session whose seq starts over: it binds the robot to
        its session whatever its seq (without this, a restarted host would be locked
        out for good).
        """
        admission = command_admission(self.session, self.applied_seq, self.mode == self.FROZEN,
                                      cmd.session, cmd.seq, cmd.reenable)
        if admission is not None:
            if admission == LATE:
                self.late_packets += 1
            elif admission == FOREIGN:
                self.foreign_commands += 1
            elif admission == SEQ_JUMP:
                self.seq_jumps += 1
            return False
        reason = command_refusal(cmd)  # the robot's rule, shared with the kernel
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
        self.session = cmd.session
        return True

    def check_watchdog(self, t: float, q: np.ndarray) -> None:
        """Freeze if RUNNING and no command was accepted for more than the timeout."""
        if self.mode == self.RUNNING and t - self.last_command_time > self._timeout:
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
        x = self._x
        x[X_Q], x[X_QD], x[X_F] = q, qd, np.asarray(foot_force).reshape(-1)
        return self.update_sample(t, x)

    def update_sample(self, t: float, x: np.ndarray) -> np.ndarray:
        """:meth:`update` on a sample vector ``x`` (SAMPLE_SIZE,) = [q | qd | f | 1]
        (see :func:`new_sample`): the simulator's allocation-free fast path."""
        if self.mode == self.RUNNING and t - self.last_command_time > self._timeout:
            self.check_watchdog(t, x[X_Q])
        servo_torque(self.compiled, x, self.tau)
        return self.tau

    @property
    def needs_foot_force(self) -> bool:
        """True if the command in force uses the foot force sensors (force control)."""
        return self.compiled.uses_force

    def joint_flags(self, q: np.ndarray) -> list[int]:
        """Joint flags (12 ints, API order) of the last tick, AT_MOTION_LIMIT at angles ``q``."""
        return _flag_list(self.compiled, self.tau.tolist(), q.tolist(), self._q_lo, self._q_hi)
