"""Control output: the one LD_COMMAND message, filled per tick and published.

A :class:`CommandWriter` owns the daemon's ``robot_command_t``. Each tick
fills it one of three ways: LIMP (no torque), the damped PD hold of a posture
(SAFE, and the command sent at exit; gains ``safety.hold_kp`` / ``hold_kd``,
no feedforward, no force control), or the whole-body controller's servo set
points (PD + feedforward + force control, eqs. 6 and 9). :meth:`publish`
stamps it (sequence number, the robot state it answers, re-enable) and sends
it. Buffers are allocated once.
"""

from __future__ import annotations

import ldlcm
import numpy as np

from lddaemon.control.controllers import ServoSetpoints
from lddaemon.core import protocol, robot, transport
from lddaemon.core.robot import NUM_JOINTS
from lddaemon.daemon.config import SafetyConfig


class CommandWriter:
    """The daemon's robot_command_t (see the module docstring).

    ``tau_limit`` (12,) [N m]: the joints' torque limits, sent as ``tau_max`` and
    their negation as ``tau_min``. ``hold_q`` (12,) [rad]: the posture held by
    LIMP's set point and the damped hold. ``session``: the daemon's session id.
    """

    def __init__(self, tp: transport.Transport, safety: SafetyConfig, tau_limit: np.ndarray,
                 session: int = 0):
        self.tp = tp
        self.safety = safety
        self.msg = protocol.new_command()
        self.msg.session = session  # the daemon's, in every command (docs/lcm.md)
        self.seq = 0  # of the last command published
        self.hold_q = np.zeros(NUM_JOINTS)
        self._tau_max = tau_limit
        self._tau_min = -tau_limit
        self._zeros = np.zeros(NUM_JOINTS)
        self._gain_k = np.zeros(NUM_JOINTS)
        self._gain_b = np.zeros(NUM_JOINTS)
        self._zero_force_gain = np.zeros((robot.NUM_LEGS, 3, 3))
        self._zero_f_d = np.zeros((robot.NUM_LEGS, 3))

    @property
    def q_d(self) -> np.ndarray:
        """The joint set points (12,) [rad] last filled."""
        return np.asarray(self.msg.q_d, dtype=float)

    def fill_limp(self) -> None:
        """Every joint LIMP (set point ``hold_q``, no gains)."""
        self._fill_uniform(ldlcm.robot_command_t.LIMP, self.hold_q, 0.0, 0.0)

    def fill_hold(self, q: np.ndarray | None = None) -> None:
        """Damped PD hold of ``q`` (12,) [rad], held from now on, or of the posture held
        (``hold_q``) without ``q``; no feedforward, no force control."""
        if q is not None:  # within the joint limits: a measured posture may lie a little beyond
            np.clip(q, robot.Q_MIN, robot.Q_MAX, out=self.hold_q)
        s = self.safety
        self._fill_uniform(ldlcm.robot_command_t.PD, self.hold_q, s.hold_kp, s.hold_kd)

    def hold_here(self) -> None:
        """The joint set points last filled become the posture the damped hold holds."""
        self.hold_q[:] = self.msg.q_d

    def fill_safe(self, last_state: ldlcm.robot_state_t | None) -> None:
        """Damped hold of the last measured posture (or limp before any state)."""
        if last_state is None:
            self.fill_limp()
        else:
            self.fill_hold(last_state.q)

    def fill_servo(self, out: ServoSetpoints) -> None:
        """The whole-body controller's servo inputs: PD + feedforward + force control."""
        protocol.fill_command(self.msg, servo_type=ldlcm.robot_command_t.PD, q_d=out.q_d,
                              qd_d=out.qd_d, k=out.k, b=out.b, ff_d=out.ff_d, force_gain=out.force_gain,
                              f_d=out.f_d, tau_min=self._tau_min, tau_max=self._tau_max)

    def _fill_uniform(self, servo_type: int, q_d: np.ndarray, kp: float, kd: float) -> None:
        z = self._zeros
        self._gain_k.fill(kp)
        self._gain_b.fill(kd)
        protocol.fill_command(self.msg, servo_type=servo_type, q_d=q_d, qd_d=z, ff_d=z,
                              k=self._gain_k, b=self._gain_b, tau_d=z,
                              force_gain=self._zero_force_gain, f_d=self._zero_f_d,
                              tau_min=self._tau_min, tau_max=self._tau_max)

    def publish(self, now_ns: int, last_state: ldlcm.robot_state_t | None, reenable: bool) -> None:
        """Stamp the command (host time ``now_ns``, the next sequence number, the robot
        state it was computed from) and publish it on LD_COMMAND. ``reenable``: ask a
        frozen robot to take commands again."""
        c = self.msg
        self.seq += 1
        c.utime = now_ns // 1000
        c.seq = self.seq
        c.state_seq = -1 if last_state is None else last_state.seq
        c.state_utime = -1 if last_state is None else last_state.utime
        c.reenable = 1 if reenable else 0
        self.tp.publish(transport.CH_COMMAND, c)

    def resend(self) -> None:
        """Publish the last command again, unchanged (lockstep: the robot may have lost it)."""
        self.tp.publish(transport.CH_COMMAND, self.msg)
