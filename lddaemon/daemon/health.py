"""Observe: one tick's robot inputs, the trunk estimate, and the faults they show.

A :class:`HealthMonitor` takes the newest LD_STATE / LD_MOCAP / LD_HEIGHTMAP
of a tick (the pacer drained LCM while waiting), updates the trunk estimate
(VICON + IMU + joints) and returns an :class:`Observation`: the estimate and
the faults observed this tick, for the supervisor to decide on:

* the inputs: STALE_STATE (robot state older than ``safety.state_timeout_ms``),
  STALE_MOCAP (trunk pose older than ``safety.mocap_timeout_ms``, counted while states
  come, while the robot should stand), BAD_INPUT (a message refused by the transport's
  validation, or a VICON pose rejected as an outlier, a state, VICON frame or height map dropped
  by the stream rules: docs/lcm.md, "Who may move the robot"): the daemon locks onto one
  robot (its boot id) and takes states, frames and maps only while their numbers and
  time stamps advance (``protocol.StreamGuard``; a replay, a reordered packet, another
  robot, a forged jump are dropped, counted in ``dropped_summary``);
* the robot's own flags: ROBOT_FROZEN (its watchdog; counted in
  ``watchdog_freezes``), ROBOT_UNDERVOLTAGE, ROBOT_KILLSWITCH, ROBOT_REFUSED,
  ROBOT_SATURATED and ROBOT_AT_LIMIT (a joint's TORQUE_SATURATED / AT_MOTION_LIMIT),
  and FOREIGN_COMMAND (it obeys another session, applied a command this daemon never
  sent, or counts refused foreign or jumping commands: someone else is commanding it);
* LINK_DEGRADED, LINK_LOST: the link's quality (lddaemon/daemon/link.py: state loss,
  command loss, the time the robot is frozen, round trip, from the states taken and the
  commands sent);
* FALL (lddaemon/estimation/falls.py), logged once with its criterion;
* FRICTION: the friction eq. 7's forces need (measured after the previous
  tick's control, :meth:`HealthMonitor.measure_friction`) beyond the
  configured coefficient;
* the daemon's own: DEADLINE (the previous tick overran), CONTROL_ERROR (the
  previous tick's control raised).
"""

from __future__ import annotations

import logging
import math
from dataclasses import dataclass

import ldlcm
import numpy as np

from lddaemon.control.friction import FLAT_NORMALS, friction_ratio
from lddaemon.control.whole_body import WholeBodyController
from lddaemon.core import protocol, robot, transport
from lddaemon.daemon.config import SafetyConfig
from lddaemon.daemon.link import LinkLevel, LinkQuality
from lddaemon.daemon.supervisor import Fault, Mode, Supervisor
from lddaemon.estimation.estimator import TrunkEstimate, TrunkEstimator
from lddaemon.estimation.falls import FallDetector
from lddaemon.model.rigid_body import RigidBodyModel
from lddaemon.planning.terrain import HeightMap

log = logging.getLogger("lddaemon")

# Dropped messages in a row that form a stream of their own (one source, advancing) after
# which it is taken (protocol.StreamGuard): a restarted robot or VICON, or the stream
# after a forged jump. 10 states = 0.1 s at 100 Hz; 10 height maps = 10 s at 1 Hz (with 3 a
# replay of the few maps of the last seconds, in order, was taken: found by the live fuzz).
RELOCK_STATES = 10
RELOCK_MOCAP_FRAMES = 10
RELOCK_HEIGHTMAPS = 10
# [s] a robot seen running for another session this recently is that host's: not re-enabled
# (taken over) by this daemon when it freezes (a live host's robot freezes in a stall).
TAKEOVER_QUIET_S = 2.0
# Modes in which the robot should be standing: the fall criteria beyond tilt are armed
# (standing up starts sitting or lying; sitting down ends low by design).
FALL_ARMED_MODES = (Mode.BALANCING, Mode.WALKING, Mode.STOPPING)
# SAFE included: a fault that cleared in SAFE would restart the stand-up every tick
MOCAP_WATCHED_MODES = (Mode.STANDING_UP, Mode.BALANCING, Mode.WALKING, Mode.STOPPING, Mode.SAFE)
FRICTION_WATCHED_MODES = (Mode.BALANCING, Mode.WALKING, Mode.STOPPING)

# robot_state_t status flags the daemon reports as its own faults (ROBOT_FROZEN has its
# own handling: re-enable, plan clock held)
_ROBOT_FLAG_FAULTS = ((ldlcm.robot_state_t.UNDERVOLTAGE, Fault.ROBOT_UNDERVOLTAGE),
                      (ldlcm.robot_state_t.KILLSWITCH, Fault.ROBOT_KILLSWITCH),
                      (ldlcm.robot_state_t.COMMAND_REFUSED, Fault.ROBOT_REFUSED))
_LINK_FAULTS = {LinkLevel.GOOD: Fault(0), LinkLevel.DEGRADED: Fault.LINK_DEGRADED,
                LinkLevel.LOST: Fault.LINK_LOST}


def _robot_faults(status: int, joint_flags) -> Fault:
    """The daemon faults of the robot's status flags and its joints' flags (12,)."""
    f = Fault(0)
    for flag, fault in _ROBOT_FLAG_FAULTS:
        if status & flag:
            f |= fault
    any_flags = 0
    for flags in joint_flags:
        any_flags |= flags
    if any_flags & ldlcm.robot_state_t.TORQUE_SATURATED:
        f |= Fault.ROBOT_SATURATED
    if any_flags & ldlcm.robot_state_t.AT_MOTION_LIMIT:
        f |= Fault.ROBOT_AT_LIMIT
    return f


@dataclass
class Observation:
    """What one tick observed. ``state``: the robot state that arrived this tick (None if
    none, or the state in use again); ``est``: the trunk estimate (None before any robot
    state); ``faults``: the faults observed; ``robot_seen``: a fresh robot state and a
    trunk pose, the robot can be controlled."""

    state: ldlcm.robot_state_t | None
    est: TrunkEstimate | None
    faults: Fault
    robot_seen: bool


def _map_key(msg: ldlcm.heightmap_t) -> tuple:
    """The grid a heightmap_t describes (not its stamp): equal keys, equal maps."""
    return (msg.nx, msg.ny, msg.x0, msg.y0, msg.resolution, msg.height)


class HealthMonitor:
    """The observe step of a tick (see the module docstring).

    ``state_in``, ``mocap_in``, ``heightmap_in``: the transport's inboxes of
    LD_STATE, LD_MOCAP, LD_HEIGHTMAP. The fall check reads the knees and feet
    of ``model`` (updated by the previous tick's control), the FRICTION check
    the forces of ``wbc``'s last solve and its friction coefficient; the
    ``supervisor``'s mode arms the checks of the standing modes.
    ``lockstep``: the robot waits for our command, a fresh state is never late
    and the VICON latency is the sender's alone. ``heightmap``: the perceived
    terrain last received (None: flat). ``session``: this daemon's session id (commands);
    ``streams``: the stream rules the three inboxes were subscribed with (their drops);
    ``link``: the link's quality, fed each state taken here and each command sent
    (:meth:`LinkQuality.on_command`, by the shell).
    """

    def __init__(self, tp: transport.Transport, state_in: transport.Inbox, mocap_in: transport.Inbox,
                 heightmap_in: transport.Inbox, estimator: TrunkEstimator, model: RigidBodyModel,
                 wbc: WholeBodyController, supervisor: Supervisor, falls: FallDetector,
                 safety: SafetyConfig, link: LinkQuality, lockstep: bool, session: int = 0,
                 streams: StreamRules | None = None):
        self.tp, self.state_in, self.mocap_in, self.heightmap_in = tp, state_in, mocap_in, heightmap_in
        self.estimator, self.model, self.wbc, self.supervisor = estimator, model, wbc, supervisor
        self.falls = falls
        self.safety = safety
        self.link = link
        self.lockstep = lockstep
        self.session = session
        self.streams = streams or StreamRules(0.01)
        self.last_mocap_frame = -1
        self._refused = (0, 0)  # the robot's foreign_commands, seq_jumps in the last state taken
        self.other_host_ns: int | None = None  # last state of the robot running for another session
        self.heightmap: HeightMap | None = None
        self._map_key: tuple | None = None  # the grid of the heightmap_t it was made from
        self.last_state: ldlcm.robot_state_t | None = None
        self.state_recv_ns = 0  # host receive time of last_state
        self.ticks_without_state = 0  # ticks since last_state was taken (lockstep: its age)
        # [ms] of robot time per such tick, rounded so that 3 ticks are 30.0 ms, not 30.000...04
        self._tick_ms = round(1e3 * link.period_s, 6)
        # Host receive time of the first state after a state outage (STALE_STATE): VICON's
        # age counts from it, not through the outage (see the STALE_MOCAP check).
        self.states_back_ns = 0
        self.vicon_age_s = 0.0  # [s] the VICON pose's age for STALE_MOCAP, at the last state
        self.mocap_recv_ns = 0
        self.mocap_sender_latency = 0.0
        self.rejected_seen = 0
        self.watchdog_freezes = 0
        self.was_frozen = False
        self.friction_ratio = 0.0  # eq. 7's forces against the ground's normals (friction.py)
        self._p_BK = np.zeros((robot.NUM_LEGS, 3))  # knees and feet in B (kinematics of the last tick)
        self._p_BF = np.zeros((robot.NUM_LEGS, 3))

    def observe(self, now_ns: int, *, overran: bool, control_failed: bool, sent_seq: int,
                R_WB_plan: np.ndarray | None) -> Observation:
        """Take this tick's inputs at host time ``now_ns`` (monotonic) and observe.

        ``overran``: the previous tick ran past its deadline; ``control_failed``:
        its control raised; ``sent_seq``: the last command sequence number sent;
        ``R_WB_plan`` (3, 3): the planned trunk orientation in W of the previous
        tick (None without a plan in force), against which the fall check
        measures tilt.
        """
        observed = Fault.DEADLINE if overran else Fault(0)
        state = self.state_in.take()
        last = self.last_state
        if state is not None and last is not None and (state.boot_id, state.seq, state.utime) == (
                last.boot_id, last.seq, last.utime):
            state = None  # the state in use again (a resend, a replay of it): no news
        if state is not None:
            if self._refusals_grew(state):
                observed |= Fault.FOREIGN_COMMAND  # the robot refused someone's commands
            if last is not None and last.boot_id != state.boot_id:
                self.link.reset()  # another robot (a restart): another link
            self.link.on_state(state.seq, state.utime, state.command_seq, state.commands_received,
                               self.state_in.count, bool(state.status & ldlcm.robot_state_t.FROZEN))
            outage_ns = self.state_in.recv_ns - self.state_recv_ns
            if last is not None and outage_ns > self.safety.state_timeout_ms * 1e6:
                self.states_back_ns = self.state_in.recv_ns
            self.last_state = state
            self.state_recv_ns = self.state_in.recv_ns
            self.ticks_without_state = 0
        else:
            self.ticks_without_state += 1
        observed |= self._take_mocap()
        hm = self.heightmap_in.take()
        if hm is not None and _map_key(hm) != self._map_key:  # a static map is resent each second:
            self._map_key = _map_key(hm)  # keep the map made from it (and its cached normals)
            grid = protocol.height_grid_from_message(hm)  # None if degenerate: flat
            self.heightmap = None if grid is None else HeightMap(grid.origin, grid.resolution, grid.heights)

        if self.tp.rejected_total != self.rejected_seen:
            self.rejected_seen = self.tp.rejected_total
            observed |= Fault.BAD_INPUT
        # from the last state *taken*: a stream of dropped ones (a replay) is no robot
        state_age_ms = math.inf if self.last_state is None else (now_ns - self.state_recv_ns) / 1e6
        if self.lockstep and self.last_state is not None:
            # The simulator waits for us: a fresh state is never late; a tick without one (a
            # state lost on the way: lddaemon.harness.lockstep; a silent simulator: app.run)
            # stands for a robot period, whatever the wall clock (a run is the same at any load).
            state_age_ms = self.ticks_without_state * self._tick_ms
        if state_age_ms > self.safety.state_timeout_ms:
            observed |= Fault.STALE_STATE
        est = None
        if self.last_state is not None:
            s = self.last_state
            mocap_latency = (now_ns - self.mocap_recv_ns) * 1e-9 + self.mocap_sender_latency
            if self.lockstep:
                mocap_latency = self.mocap_sender_latency
            if state is not None:
                est = self.estimator.update_robot(s.utime * 1e-6, s.q, s.qd, s.imu_gyro, s.imu_acc,
                                                  np.asarray(s.foot_force), mocap_latency, self.model.R_WL)
                # VICON's age as a fault counts only while states come: through a state
                # outage (STALE_STATE's own fault) the estimate is not propagated, and when
                # the states return the VICON frames return a few ms after them. Counted
                # through it, the first tick after a 200 ms stall of the robot (sim_robot:
                # also the VICON's source) saw a stale pose and stood the robot up instead
                # of resuming its walk (docs/faults.md, F18).
                outage_s = 0.0 if self.lockstep else max(0, self.states_back_ns - self.mocap_recv_ns) * 1e-9
                self.vicon_age_s = max(0.0, mocap_latency - outage_s)
            else:
                est = self.estimator.estimate
            observed |= _robot_faults(s.status, s.joint_flags)
            if s.command_seq > sent_seq or s.session not in (0, self.session):
                observed |= Fault.FOREIGN_COMMAND  # it obeys another host
                if state is not None and not s.status & ldlcm.robot_state_t.FROZEN:
                    self.other_host_ns = self.state_recv_ns  # ... which is commanding it now
            frozen = bool(s.status & ldlcm.robot_state_t.FROZEN)
            if frozen:
                observed |= Fault.ROBOT_FROZEN
                if not self.was_frozen:
                    self.watchdog_freezes += 1
            self.was_frozen = frozen
            if self.estimator.has_pose and self.vicon_age_s * 1e3 > self.safety.mocap_timeout_ms \
                    and self.supervisor.mode in MOCAP_WATCHED_MODES:
                observed |= Fault.STALE_MOCAP
            if self.estimator.has_pose:
                observed |= self._check_fall(est, s, R_WB_plan)
        robot_seen = self.last_state is not None and not (observed & Fault.STALE_STATE) \
            and self.estimator.has_pose

        observed |= _LINK_FAULTS[self.link.level]
        if control_failed:
            observed |= Fault.CONTROL_ERROR  # raised in the previous tick
        if self.friction_ratio > self.wbc.config.friction_coefficient \
                and self.supervisor.mode in FRICTION_WATCHED_MODES:
            observed |= Fault.FRICTION  # measured in the previous tick's command
        return Observation(state, est, observed, robot_seen)

    def _take_mocap(self) -> Fault:
        """The newest VICON frame into the estimator; BAD_INPUT if its pose is an outlier."""
        mocap = self.mocap_in.take()
        if mocap is None or mocap.frame_number == self.last_mocap_frame:
            return Fault(0)
        self.last_mocap_frame = mocap.frame_number
        if not self.estimator.update_mocap(mocap.frame_number, mocap.trunk_pos, mocap.trunk_quat,
                                           mocap.trunk_age):
            if self.estimator.mocap_rejected == 1:
                log.warning("VICON frame %d rejected: its trunk pose jumps (counted from now on)",
                            mocap.frame_number)
            return Fault.BAD_INPUT  # an outlier pose: rejected, not used
        if mocap.trunk_age == 0:  # only a frame that saw the trunk refreshes its pose
            self.mocap_recv_ns = self.mocap_in.recv_ns
            self.mocap_sender_latency = max(0.0, (mocap.utime - mocap.capture_utime) * 1e-6)
        return Fault(0)

    def _refusals_grew(self, state: ldlcm.robot_state_t) -> bool:
        """True if the robot refused commands of another session or with a jumping seq since
        the last state taken (someone else sends it commands)."""
        now = (state.foreign_commands, state.seq_jumps)
        same_robot = self.last_state is not None and self.last_state.boot_id == state.boot_id
        grew = same_robot and (now[0] > self._refused[0] or now[1] > self._refused[1])
        self._refused = now
        return grew

    def may_take_over(self, now_ns: int) -> bool:
        """False while another session has commanded the robot within TAKEOVER_QUIET_S: a
        second daemon does not re-enable (take) a robot that froze under a live host;
        a restarted one (the old host gone quiet) does."""
        return self.other_host_ns is None or now_ns - self.other_host_ns > TAKEOVER_QUIET_S * 1e9

    def take_repeated_state(self) -> bool:
        """Lockstep: True (and consumed) if the fresh state is one already controlled.

        The simulator resends its state when our command seems lost; ticking on
        it again would advance control time twice for one simulated period.
        """
        m = self.state_in.msg
        if self.state_in.fresh and self.last_state is not None and m.seq == self.last_state.seq:
            self.state_in.take()
            return True
        return False

    def _check_fall(self, est: TrunkEstimate, s: ldlcm.robot_state_t, R_WB_plan: np.ndarray | None) -> Fault:
        """Fault.FALL if a fall criterion fires (lddaemon/estimation/falls.py); logs the
        criterion and its measured value once, when the fall is first seen.

        Knees and feet come from the forward kinematics of the last tick's model update
        (taken into B, so the pose of this tick places them); the model is updated every
        tick of the armed modes, so they are one tick (10 ms) old at most.
        """
        m, sv = self.model, self.supervisor
        armed = sv.mode in FALL_ARMED_MODES
        if armed:
            p_WB_model = m.q[:3]  # the trunk position of that update
            np.matmul(m.p_WK - p_WB_model, m.R_WB, out=self._p_BK)  # R_WB^T (p_WK - p_WB), row-wise
            np.matmul(m.p_WF - p_WB_model, m.R_WB, out=self._p_BF)
        # Tilt against the plan's trunk (tilted with the terrain) while one is in force.
        R_ref = R_WB_plan if armed else None
        verdict = self.falls.update(est.t, armed, est.p_WB, est.R_WB, self._p_BK, self._p_BF,
                                    est.contact, est.foot_force_W, np.asarray(s.imu_acc), self.heightmap,
                                    R_ref)
        if verdict is None:
            return Fault(0)
        if not sv.faults.active & Fault.FALL:
            log.warning("fall detected in %s: %s", sv.mode.name, verdict.describe())
        return Fault.FALL

    def ground_normals(self) -> np.ndarray:
        """Unit normals (4, 3) of the perceived ground at the feet (measured positions;
        vertical without a height map)."""
        return FLAT_NORMALS if self.heightmap is None else self.heightmap.normal_at(self.model.p_WF[:, :2])

    def measure_friction(self, stance: np.ndarray, normals: np.ndarray) -> None:
        """The friction the last solve's forces (eq. 7) need at the ``stance`` (4,) feet
        (measured positions) against the perceived ground's ``normals`` (4, 3)
        (:meth:`ground_normals`); FRICTION from the next tick while it exceeds the
        configured coefficient (:meth:`observe`)."""
        self.friction_ratio = min(friction_ratio(self.wbc.lam_W, stance, normals),
                                  ldlcm.daemon_status_t.FRICTION_RATIO_PULL)


class StreamRules:
    """The daemon's stream rules for LD_STATE, LD_MOCAP, LD_HEIGHTMAP (docs/lcm.md, "Who may
    move the robot"): one :class:`protocol.StreamGuard` each, run by the transport as each
    message arrives (``Transport.subscribe(guard=...)``): a refused one is counted (STREAM)
    and never replaces the newest taken. ``period_s``: the host period (one robot state
    per period). The first drop of each kind and every relock are logged."""

    def __init__(self, period_s: float):
        self.state_guard = protocol.StreamGuard(RELOCK_STATES, period_s)
        self.mocap_guard = protocol.StreamGuard(RELOCK_MOCAP_FRAMES)
        self.heightmap_guard = protocol.StreamGuard(RELOCK_HEIGHTMAPS)

    def state(self, msg: ldlcm.robot_state_t) -> str | None:
        return _admit(self.state_guard, msg.boot_id, msg.seq, msg.utime, "robot state", "robot boot id")

    def mocap(self, msg: ldlcm.mocap_t) -> str | None:
        return _admit(self.mocap_guard, 0, msg.frame_number, msg.utime, "VICON frame", "VICON")

    def heightmap(self, msg: ldlcm.heightmap_t) -> str | None:
        return _admit(self.heightmap_guard, 0, msg.seq, msg.utime, "height map", "height map sender")

    def summary(self) -> str:
        """What the rules dropped, as one line (logged at exit)."""
        parts = []
        for name, g in (("states", self.state_guard), ("VICON frames", self.mocap_guard),
                        ("height maps", self.heightmap_guard)):
            counts = " ".join(f"{k}={n}" for k, n in g.dropped.items())
            parts.append(f"{name} {counts} relocks={g.relocks}")
        return "stream rules dropped " + "; ".join(parts)


def _admit(guard: protocol.StreamGuard, source: int, number: int, utime: int, what: str, sender: str
           ) -> str | None:
    """``guard``'s verdict on a message, with its log lines: the first drop of each reason,
    the stream locked onto and every relock."""
    locked, relocks = guard.source, guard.relocks
    reason = guard.admit(source, number, utime)
    if reason is not None:
        if guard.dropped[reason] == 1:
            log.warning("%s %d dropped: %s (counted from now on)", what, number, reason)
        return f"{reason} ({what} {number})"
    if locked is None:
        log.info("%s %x: locked onto", sender, source)
    elif guard.relocks != relocks:
        log.warning("%s %x, %s %d taken after %d dropped in a row: a restarted sender, or the stream "
                    "after a jump", sender, source, what, number, guard.relock_after)
    return None
