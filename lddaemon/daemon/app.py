"""The lddaemon process: wires estimation, planning and control to LCM and a clock.

One :class:`Daemon` tick (10 ms)::

    take newest LD_STATE / LD_MOCAP / LD_HEIGHTMAP (the pacer drained LCM while waiting)
    -> estimate (VICON + IMU + joints)  -> health checks -> Supervisor picks the mode
    -> reference for the mode (stand-up, plan sample, hold, sit)
    -> WholeBodyController (ID eq. 4, lambda eq. 7, mapping of eqs. 6 and 9)
    -> publish LD_COMMAND and LD_STATUS

No physics lives here. An exception inside a tick becomes the CONTROL_ERROR
fault (safe command published, logged once), never an exit. Signal handlers
only set flags; the loop acts on them (SIGTERM/SIGINT: publish the safe
command, STOPPING=1, exit; SIGHUP: reload gains and planner parameters at the
next tick boundary).
"""

from __future__ import annotations

import logging
import math
import signal
import sys
import threading
import time
from dataclasses import dataclass, replace

import ldlcm
import numpy as np

from lddaemon.control.controllers import ControllerConfig, ControllerSpec
from lddaemon.control.friction import friction_ratio
from lddaemon.control.whole_body import WholeBodyController, WholeBodyReference
from lddaemon.core import config as configlib
from lddaemon.core import protocol, robot, transport
from lddaemon.core.robot import NUM_JOINTS, RobotConfig
from lddaemon.daemon import rate
from lddaemon.daemon.operator import SPEED_RANGE, OperatorDesk
from lddaemon.daemon.realtime import RealtimeConfig, setup_realtime
from lddaemon.daemon.sdnotify import Notifier
from lddaemon.daemon.supervisor import Fault, Mode, Requests, Supervisor, fault_names
from lddaemon.daemon.walking import WalkCommand, Walker, trunk_yaw
from lddaemon.estimation.estimator import EstimatorConfig, TrunkEstimator
from lddaemon.estimation.falls import FallConfig, FallDetector
from lddaemon.model.rigid_body import RigidBodyModel
from lddaemon.planning.params import PlannerConfig
from lddaemon.planning.posture import JointTrajectory, sitting_joint_angles, standing_joint_angles
from lddaemon.planning.references import generalized_reference
from lddaemon.planning.terrain import HeightMap

log = logging.getLogger("lddaemon")

# Lockstep: wall time without a robot state after which it counts as stale [s].
LOCKSTEP_STALE_S = 2.0
# [s] of robot time: a state at most this much older than the last one used was
# reordered by the link (jitter of tens of ms) and is dropped; an older one is a
# restarted robot whose clock began again.
REORDER_WINDOW_S = 0.5
PLANNER_SWITCH_INTERVAL_S = 0.0005  # [s] GIL hand-over while the planner thread runs
# Modes in which the robot should be standing: the fall criteria beyond tilt are armed
# (standing up starts sitting or lying; sitting down ends low by design).
FALL_ARMED_MODES = (Mode.BALANCING, Mode.WALKING, Mode.STOPPING)


@dataclass(frozen=True)
class SafetyConfig:
    """Safety limits (config/daemon.yaml ``safety``).

    state_timeout_ms: robot state older than this -> SAFE (issue default 30 ms);
    mocap_timeout_ms: trunk pose older than this while standing or walking ->
    SAFE; hold_kp [N m/rad] / hold_kd [N m s/rad]: the damped posture hold of SAFE
    and of the command sent at exit; limp_after_s: time in SAFE after a fall
    or e-stop before the joints go limp; resume_within_s: a stale state that
    recovers within this time returns to the interrupted mode (stall tolerance).
    """

    state_timeout_ms: float
    mocap_timeout_ms: float
    hold_kp: float
    hold_kd: float
    limp_after_s: float
    resume_within_s: float

    def __post_init__(self):
        for name in ("state_timeout_ms", "mocap_timeout_ms", "limp_after_s", "resume_within_s"):
            if not getattr(self, name) > 0:
                raise ValueError(f"{name} must be > 0")
        if self.hold_kp < 0 or self.hold_kd < 0:
            raise ValueError("hold gains must be >= 0")


@dataclass(frozen=True)
class BehaviourConfig:
    """What the daemon does by itself (config/daemon.yaml ``behaviour``).

    auto_stand: stand up as soon as the robot is seen; auto_walk: walk the
    course after balance_s [s] of balancing; walk_distance_m: length of the
    course, a goal straight ahead of the trunk (also the walk of a START that
    names no goal); speed_mps: desired speed (the planner's v-bar_x, the one
    source of it); goal_tolerance_m / goal_tolerance_deg: a walk that ends this
    close to its goal has reached it;
    standup_s / sit_s: duration of the stand-up / sit-down motions [s];
    sit_height_m: trunk origin above the feet when sitting [m];
    sit_after_walk: sit and go limp at the end of the course.
    """

    auto_stand: bool
    auto_walk: bool
    sit_after_walk: bool
    balance_s: float
    walk_distance_m: float
    speed_mps: float
    goal_tolerance_m: float
    goal_tolerance_deg: float
    standup_s: float
    sit_s: float
    sit_height_m: float

    def __post_init__(self):
        if not (self.standup_s > 0 and self.sit_s > 0 and self.balance_s >= 0):
            raise ValueError("standup_s and sit_s must be > 0, balance_s >= 0")
        if not self.walk_distance_m >= 0:
            raise ValueError("walk_distance_m must be >= 0")
        if not SPEED_RANGE[0] < self.speed_mps <= SPEED_RANGE[1]:
            raise ValueError(f"speed_mps must be in ({SPEED_RANGE[0]}, {SPEED_RANGE[1]}] m/s")
        if not (self.goal_tolerance_m > 0 and self.goal_tolerance_deg > 0):
            raise ValueError("goal_tolerance_m and goal_tolerance_deg must be > 0")


@dataclass(frozen=True)
class DaemonConfig:
    """config/daemon.yaml. ``period_s`` is the host control period (0.01: 100 Hz)."""

    period_s: float
    controller: str
    standup_controller: str
    safety: SafetyConfig
    fall: FallConfig
    behaviour: BehaviourConfig
    estimator: EstimatorConfig
    realtime: RealtimeConfig

    def __post_init__(self):
        if not 0.001 <= self.period_s <= 0.1:
            raise ValueError(f"period_s must be in [0.001, 0.1], got {self.period_s}")
        ControllerSpec.parse(self.controller)
        ControllerSpec.parse(self.standup_controller)


@dataclass(frozen=True)
class Configs:
    """Everything the daemon loads at start-up (and partly reloads on SIGHUP)."""

    daemon: DaemonConfig
    robot: RobotConfig
    controller: ControllerConfig
    planner: PlannerConfig


def load_configs(daemon_file: str = "daemon", overrides: dict | None = None) -> Configs:
    """Load config/daemon.yaml, robot.yaml, controller.yaml, planner.yaml (strict)."""
    return Configs(
        daemon=configlib.load(DaemonConfig, daemon_file, overrides),
        robot=configlib.load(RobotConfig, "robot"),
        controller=configlib.load(ControllerConfig, "controller"),
        planner=configlib.load(PlannerConfig, "planner"),
    )


# robot_state_t status flags the daemon reports as its own faults (ROBOT_FROZEN has its
# own handling: re-enable, plan clock held)
_ROBOT_FLAG_FAULTS = ((ldlcm.robot_state_t.UNDERVOLTAGE, Fault.ROBOT_UNDERVOLTAGE),
                      (ldlcm.robot_state_t.KILLSWITCH, Fault.ROBOT_KILLSWITCH),
                      (ldlcm.robot_state_t.COMMAND_REFUSED, Fault.ROBOT_REFUSED))


def _robot_faults(status: int) -> Fault:
    f = Fault(0)
    for flag, fault in _ROBOT_FLAG_FAULTS:
        if status & flag:
            f |= fault
    return f


class Daemon:
    """One control tick at a time; see the module docstring.

    ``lockstep``: ticks are paced by robot states (the simulator waits for our
    command); all control timing then runs on the robot clock, so a run is
    reproducible.
    """

    def __init__(self, cfgs: Configs, tp: transport.Transport, lockstep: bool = False,
                 notifier: Notifier | None = None):
        self.cfgs = cfgs
        d = cfgs.daemon
        self.tp = tp
        self.lockstep = lockstep
        self.notifier = notifier or Notifier()
        self.period = d.period_s
        self.state_in = tp.subscribe(transport.CH_STATE, ldlcm.robot_state_t, protocol.validate_robot_state)
        self.mocap_in = tp.subscribe(transport.CH_MOCAP, ldlcm.mocap_t, protocol.validate_mocap)
        self.heightmap_in = tp.subscribe(transport.CH_HEIGHTMAP, ldlcm.heightmap_t,
                                         protocol.validate_heightmap)
        self.requests = Requests()
        self.model = RigidBodyModel(cfgs.robot)
        self.estimator = TrunkEstimator(d.estimator)
        self.wbc = WholeBodyController(self.model, cfgs.robot, cfgs.controller)
        self.standup_spec = ControllerSpec.parse(d.standup_controller)
        self.supervisor = Supervisor(auto_stand=d.behaviour.auto_stand, auto_walk=d.behaviour.auto_walk,
                                     sit_after_walk=d.behaviour.sit_after_walk,
                                     balance_s=d.behaviour.balance_s,
                                     limp_after_s=d.safety.limp_after_s,
                                     resume_s=d.safety.resume_within_s)
        self.command = protocol.new_command()
        self.status = ldlcm.daemon_status_t()
        self.tick_count = 0
        self.command_seq = 0
        self.heightmap: HeightMap | None = None
        b = d.behaviour
        self.walker = Walker(cfgs.planner, self.period,
                             (b.goal_tolerance_m, math.radians(b.goal_tolerance_deg)))
        self.operator = OperatorDesk(tp, self.requests, self.wbc, self.walker, self.supervisor,
                                     self.estimator, ControllerSpec.parse(d.controller), b)
        tp.subscribe(transport.CH_OPERATOR, ldlcm.operator_command_t, protocol.validate_operator_command,
                     on_message=self.operator.on_command)
        self.plan_ref = None  # planning Reference of the current tick
        self.distance = 0.0  # path length of the trunk while walking [m]
        self._last_xy: np.ndarray | None = None
        self.joint_traj: JointTrajectory | None = None
        self.hold_q = np.zeros(NUM_JOINTS)
        self.last_state: ldlcm.robot_state_t | None = None
        self.reordered_states = 0  # states that arrived after a newer one (dropped)
        self.last_mocap_frame = -1
        self.mocap_recv_ns = 0
        self.mocap_sender_latency = 0.0
        self.rejected_seen = 0
        self._control_failed = False
        self.watchdog_freezes = 0
        self.was_frozen = False
        self.ready_sent = False
        self.healthy = False
        self.steps = 0
        self.foothold_error = -1.0
        self.friction_ratio = 0.0  # eq. 7's forces against the ground's normals (friction.py)
        self._fault_log: dict[Fault, tuple[int, int]] = {}  # fault -> (last logged start [ns], unlogged)
        self._swing_leg = -1
        self._swing_target = np.zeros(3)
        self.q_pin = np.zeros(robot.NQ)
        self.v_pin = np.zeros(robot.NV)
        self._ref = WholeBodyReference.zeros()
        self._zeros = np.zeros(NUM_JOINTS)
        # Buffers of the limp / hold commands (filled per tick, allocated once).
        self._gain_k = np.zeros(NUM_JOINTS)
        self._gain_b = np.zeros(NUM_JOINTS)
        self._zero_force_gain = np.zeros((robot.NUM_LEGS, 3, 3))
        self._zero_f_d = np.zeros((robot.NUM_LEGS, 3))
        self._ref_qv = (np.zeros(robot.NQ), np.zeros(robot.NV))  # generalized_reference's q, v
        self._status_faults: Fault | None = None  # faults whose names the status holds
        self.falls = FallDetector(d.fall, self.model.total_mass)
        self._p_BK = np.zeros((robot.NUM_LEGS, 3))  # knees and feet in B (kinematics of the last tick)
        self._p_BF = np.zeros((robot.NUM_LEGS, 3))
        self.stand_q = standing_joint_angles(cfgs.planner)
        self.sit_q = sitting_joint_angles(cfgs.planner, d.behaviour.sit_height_m)

    def reload(self, cfgs: Configs) -> None:
        """SIGHUP: new gains and planner parameters; takes effect at the next plan."""
        self.cfgs = replace(self.cfgs, controller=cfgs.controller, planner=cfgs.planner)
        self.wbc.set_config(cfgs.controller)
        self.walker.cfg = cfgs.planner
        log.info("reloaded controller and planner parameters")

    def _is_reordered(self, state: ldlcm.robot_state_t) -> bool:
        """True (counted in ``reordered_states``) for a state older than the last one used,
        by at most REORDER_WINDOW_S of robot time: link jitter delivered it late. An
        older one still is a restarted robot (its clock starts again) and is taken."""
        last = self.last_state
        if last is None:
            return False
        age_us = last.utime - state.utime
        if 0 < age_us <= REORDER_WINDOW_S * 1e6 or (age_us == 0 and state.seq == last.seq):
            self.reordered_states += 1
            if self.reordered_states == 1:
                log.warning("robot state %d arrived after state %d: dropped (counted from now on)",
                            state.seq, last.seq)
            return True
        return False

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

    # --- one tick -------------------------------------------------------------------

    def tick(self, now_ns: int, overran: bool = False) -> None:
        """Run one control tick at host time ``now_ns`` (monotonic) and publish.

        ``overran``: the previous tick ran past its deadline (DEADLINE fault).
        """
        self.tick_count += 1
        observed = Fault.DEADLINE if overran else Fault(0)
        d = self.cfgs.daemon
        state = self.state_in.take()
        if state is not None and self._is_reordered(state):
            state = None  # an older state overtaken on the link: this tick has none
        if state is not None:
            self.last_state = state
        mocap = self.mocap_in.take()
        if mocap is not None and mocap.frame_number != self.last_mocap_frame:
            self.last_mocap_frame = mocap.frame_number
            if not self.estimator.update_mocap(mocap.frame_number, mocap.trunk_pos, mocap.trunk_quat,
                                               mocap.trunk_age):
                observed |= Fault.BAD_INPUT  # an outlier pose: rejected, not used
                if self.estimator.mocap_rejected == 1:
                    log.warning("VICON frame %d rejected: its trunk pose jumps (counted from now on)",
                                mocap.frame_number)
            elif mocap.trunk_age == 0:  # only a frame that saw the trunk refreshes its pose
                self.mocap_recv_ns = self.mocap_in.recv_ns
                self.mocap_sender_latency = max(0.0, (mocap.utime - mocap.capture_utime) * 1e-6)
        hm = self.heightmap_in.take()
        if hm is not None:
            grid = protocol.height_grid_from_message(hm)  # None if degenerate: flat
            self.heightmap = None if grid is None else HeightMap(grid.origin, grid.resolution, grid.heights)

        if self.tp.rejected_total != self.rejected_seen:
            self.rejected_seen = self.tp.rejected_total
            observed |= Fault.BAD_INPUT
        state_age_ms = math.inf if self.last_state is None else (now_ns - self.state_in.recv_ns) / 1e6
        if self.lockstep and state is not None:
            state_age_ms = 0.0  # the simulator waits for us: a fresh state is never late
        if state_age_ms > d.safety.state_timeout_ms:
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
            else:
                est = self.estimator.estimate
            observed |= _robot_faults(s.status)
            if s.command_seq > self.command_seq:  # a seq this daemon never sent
                observed |= Fault.FOREIGN_COMMAND
            frozen = bool(s.status & ldlcm.robot_state_t.FROZEN)
            if frozen:
                observed |= Fault.ROBOT_FROZEN
                if not self.was_frozen:
                    self.watchdog_freezes += 1
            self.was_frozen = frozen
            # SAFE included: a fault that cleared in SAFE would restart the stand-up every tick
            if self.estimator.has_pose and est.mocap_age * 1e3 > d.safety.mocap_timeout_ms \
                    and self.supervisor.mode in (Mode.STANDING_UP, Mode.BALANCING, Mode.WALKING,
                                                 Mode.STOPPING, Mode.SAFE):
                observed |= Fault.STALE_MOCAP
            if self.estimator.has_pose:
                observed |= self._check_fall(est, s)
        robot_seen = self.last_state is not None and not (observed & Fault.STALE_STATE) \
            and self.estimator.has_pose

        if self._control_failed:
            observed |= Fault.CONTROL_ERROR  # raised in the previous tick (see below)
        if self.friction_ratio > self.wbc.config.friction_coefficient \
                and self.supervisor.mode in (Mode.BALANCING, Mode.WALKING, Mode.STOPPING):
            observed |= Fault.FRICTION  # measured in the previous tick's command
        try:
            self._control(est, observed, robot_seen)
            self._control_failed = False
        except Exception:  # noqa: BLE001 - a tick never kills the loop: safe command, fault
            if not self._control_failed:
                log.exception("control step failed; holding posture")
            # The fault enters the fault set at the next tick, through the supervisor like
            # every other fault (so its edges are logged); this tick already holds.
            self._control_failed = True
            self.supervisor.force(Mode.SAFE)
            self.fill_safe_command()
        self._log_ignored_requests()
        self.operator.answer_requests()  # what this tick did with START / STOP / STAND / RESET / ESTOP
        self.requests.clear()
        self._log_fault_edges(now_ns)
        self.healthy = not (self.supervisor.faults.active & (Fault.STALE_STATE | Fault.CONTROL_ERROR))
        self._publish_command(now_ns)
        if not self.ready_sent and state is not None:
            self.ready_sent = True
            self.notifier.ready("first robot state received")
            log.info("robot state received: ready")

    def _check_fall(self, est, s: ldlcm.robot_state_t) -> Fault:
        """Fault.FALL if a fall criterion fires (lddaemon/estimation/falls.py); logs the
        criterion and its measured value once, when the fall is first seen.

        Knees and feet come from the forward kinematics of the last tick's model update
        (taken into B, so the pose of this tick places them); the model is updated every
        tick of the armed modes, so they are one tick (10 ms) old at most.
        """
        m = self.model
        armed = self.supervisor.mode in FALL_ARMED_MODES
        if armed:
            p_WB_model = self.q_pin[:3]
            np.matmul(m.p_WK - p_WB_model, m.R_WB, out=self._p_BK)  # R_WB^T (p_WK - p_WB), row-wise
            np.matmul(m.p_WF - p_WB_model, m.R_WB, out=self._p_BF)
        # Tilt against the plan's trunk (tilted with the terrain) while one is in force.
        R_ref = self.plan_ref.R_WB if armed and self.plan_ref is not None else None
        verdict = self.falls.update(est.t, armed, est.p_WB, est.R_WB, self._p_BK, self._p_BF,
                                    est.contact, est.foot_force_W, np.asarray(s.imu_acc), self.heightmap,
                                    R_ref)
        if verdict is None:
            return Fault(0)
        if not self.supervisor.faults.active & Fault.FALL:
            log.warning("fall detected in %s: %s", self.supervisor.mode.name, verdict.describe())
        return Fault.FALL

    def _log_ignored_requests(self) -> None:
        """An operator START / STAND / STOP that arrives in SAFE is not acted on (nor kept for
        later: a walk must not start by itself when a fault clears); say so."""
        r, sv = self.requests, self.supervisor
        if sv.mode == Mode.SAFE and (r.start or r.stand or r.stop):
            names = [n for n in ("start", "stand", "stop") if getattr(r, n)]
            log.warning("operator %s ignored: SAFE (faults %s); send it again when the fault clears",
                        "/".join(names), fault_names(sv.faults.active) or "-")

    def _control(self, est, observed: Fault, robot_seen: bool) -> None:
        sv = self.supervisor
        was = sv.mode
        w = self.walker
        if self.operator.pending_walk is not None and was == Mode.BALANCING:
            self.requests.start = True  # a GOTO / VELOCITY sent before the robot stood
        standup_done = self.joint_traj is not None and was == Mode.STANDING_UP and self.joint_traj.done
        sit_done = self.joint_traj is not None and was == Mode.SITTING and self.joint_traj.done
        walk_done = w.plan is not None and was in (Mode.WALKING, Mode.STOPPING) and w.done
        speed = self.operator.speed
        if walk_done and was == Mode.WALKING and est is not None and robot_seen and w.arrive(
                self.model.p_WF.copy(), est.p_WB, trunk_yaw(est.quat_WB), speed, self.heightmap):
            walk_done = False  # one more walk to correct the arrival
        stop_point = w.plan is not None and was == Mode.STOPPING and w.four_leg()
        mode = sv.step(self.period, observed, self.requests, robot_seen=robot_seen,
                       standup_done=standup_done, walk_done=walk_done,
                       stop_point_reached=stop_point, sit_done=sit_done)
        if mode != was:
            log.info("mode %s -> %s", was.name, mode.name)
        if est is None or mode in (Mode.WAITING, Mode.LIMP):
            self.fill_limp_command()
            return
        if mode == Mode.SAFE:
            if sv.entered:
                self.hold_q[:] = est.q
            self.fill_hold_command(self.hold_q)
            return
        self.q_pin[:], self.v_pin[:] = robot.pinocchio_state(est.p_WB, est.quat_WB, est.v_WB_W, est.w_WB_B,
                                                             est.q, est.qd, self.model.ordering)
        self.model.update(self.q_pin, self.v_pin)
        spec = self.operator.spec
        ref = self._ref
        if mode in (Mode.STANDING_UP, Mode.SITTING):
            if sv.entered:
                b = self.cfgs.daemon.behaviour
                self.joint_traj = (JointTrajectory(est.q, self.stand_q, b.standup_s)
                                   if mode == Mode.STANDING_UP
                                   else JointTrajectory(self.command_q_d(), self.sit_q, b.sit_s))
            self.joint_traj.sample(self.joint_traj.t + self.period, ref.q_d, ref.qd_d,
                                   ref.joint_accelerations())
            ref.vdot_d[:robot.NV_BASE] = 0.0  # quasi-static: the ID carries the weight on four feet
            ref.stance[:] = True
            spec = self.standup_spec
            self.plan_ref = None
        else:
            self._walk_reference(mode, was, est, observed, ref)
        self._finish_command(ref, spec)

    def _finish_command(self, ref: WholeBodyReference, spec: ControllerSpec) -> None:
        """Eqs. 4, 6, 7, 9 for ``ref`` under ``spec``, written into the command."""
        out = self.wbc.compute(ref, spec)
        self._check_friction(ref.stance)
        protocol.fill_command(self.command, servo_type=ldlcm.robot_command_t.PD, q_d=out.q_d,
                              qd_d=out.qd_d, k=out.k, b=out.b, ff_d=out.ff_d, force_gain=out.force_gain,
                              f_d=out.f_d, tau_min=-self.wbc.tau_limit, tau_max=self.wbc.tau_limit)

    def _check_friction(self, stance: np.ndarray) -> None:
        """The friction eq. 7's forces need at the stance feet (measured positions) against
        the perceived ground's normals (flat without a height map); FRICTION from the next
        tick while it exceeds the configured coefficient (:meth:`tick`)."""
        p = self.model.p_WF
        normals = _UP if self.heightmap is None else self.heightmap.normal_at(p[:, :2])
        self.friction_ratio = min(friction_ratio(self.wbc.lam_W, stance, normals),
                                  ldlcm.daemon_status_t.FRICTION_RATIO_PULL)

    def _track_touchdown(self, swing_leg: int) -> None:
        """At a planned touch-down: count it and measure the foothold error (Table I).

        ``swing_leg``: the plan's swing leg this tick (-1 for none). The error is
        the estimated foot position (VICON + kinematics) against the planned one.
        """
        prev = self._swing_leg
        if prev >= 0 and swing_leg != prev:
            self.steps += 1
            self.foothold_error = float(np.linalg.norm(self.model.p_WF[prev] - self._swing_target))
        self._swing_leg = swing_leg

    def _walk_reference(self, mode: Mode, was: Mode, est, observed: Fault, ref: WholeBodyReference) -> None:
        """BALANCING, WALKING, STOPPING: the walk's reference (or the posture held)."""
        sv, w = self.supervisor, self.walker
        yaw = trunk_yaw(est.quat_WB)
        if mode == Mode.WALKING and sv.entered:
            cmd, self.operator.pending_walk = self.operator.pending_walk, None
            if cmd is None:  # START or the automatic walk: the course straight ahead
                dist = self.operator.walk_distance
                cmd = WalkCommand(goal=(float(est.p_WB[0] + dist * math.cos(yaw)),
                                        float(est.p_WB[1] + dist * math.sin(yaw)), yaw))
            w.set_command(cmd)
            self.distance = 0.0
            self._last_xy = est.p_WB[:2].copy()
            self._swing_leg = -1
            if not w.start(self.model.p_WF.copy(), est.p_WB.copy(), yaw, self.operator.speed, self.heightmap):
                sv.force(Mode.BALANCING)  # nothing to walk: balance (reason in the status, logged)
                mode = Mode.BALANCING
        elif mode == Mode.BALANCING and was in (Mode.WALKING, Mode.STOPPING):
            w.finish(est.p_WB, yaw)
        if w.plan is None:
            self._hold_reference(ref)
            self.plan_ref = None
            return
        # A frozen robot holds its joints (its watchdog): the plan waits with it, so that
        # the references do not jump ahead when the robot is re-enabled.
        advance = not observed & Fault.ROBOT_FROZEN
        if advance and (mode == Mode.WALKING or (mode == Mode.STOPPING and not w.four_leg())):
            w.advance(self.model.p_WF.copy(), self.operator.speed, self.heightmap,
                      replan=mode == Mode.WALKING)
        self._track_touchdown(w.plan.phase_at(w.t).swing_leg)
        if mode in (Mode.WALKING, Mode.STOPPING):  # a swing foot on unperceived terrain stops there
            w.plan.touch_down_early(w.t, est.contact, self.model.p_WF)
            xy = est.p_WB[:2]
            self.distance += float(np.hypot(*(xy - self._last_xy)))
            self._last_xy = xy.copy()
        r = w.reference(est.p_WB, yaw) if mode in (Mode.WALKING, Mode.STOPPING) else w.reference()
        generalized_reference(r, self.model.ordering, out=(*self._ref_qv, ref.vdot_d))
        ref.q_d[:] = r.q_d
        ref.qd_d[:] = r.qd_d
        ref.stance[:] = r.stance
        self.plan_ref = r
        if r.swing_leg >= 0:
            self._swing_target[:] = w.to_world(r.p_WF_touchdown)  # where the robot is to step, in W

    def close(self) -> None:
        """Stop the planner thread (a plan being made is abandoned)."""
        self.walker.close()

    def _hold_reference(self, ref: WholeBodyReference) -> None:
        """Hold the joint angles last commanded, at rest on four feet (while planning)."""
        ref.q_d[:] = self.command.q_d
        ref.qd_d[:] = 0.0
        ref.vdot_d[:] = 0.0
        ref.stance[:] = True

    def command_q_d(self) -> np.ndarray:
        return np.asarray(self.command.q_d, dtype=float)

    # --- commands ------------------------------------------------------------------------

    def fill_limp_command(self) -> None:
        self._fill_uniform(ldlcm.robot_command_t.LIMP, self.hold_q, 0.0, 0.0)

    def fill_hold_command(self, q_hold: np.ndarray) -> None:
        """Damped PD hold of ``q_hold`` (no feedforward, no force control)."""
        s = self.cfgs.daemon.safety
        self._fill_uniform(ldlcm.robot_command_t.PD, q_hold, s.hold_kp, s.hold_kd)

    def _fill_uniform(self, servo_type: int, q_d: np.ndarray, kp: float, kd: float) -> None:
        z = self._zeros
        self._gain_k.fill(kp)
        self._gain_b.fill(kd)
        protocol.fill_command(self.command, servo_type=servo_type, q_d=q_d, qd_d=z, ff_d=z,
                              k=self._gain_k, b=self._gain_b, tau_d=z,
                              force_gain=self._zero_force_gain, f_d=self._zero_f_d,
                              tau_min=-self.wbc.tau_limit, tau_max=self.wbc.tau_limit)

    def fill_safe_command(self) -> None:
        """Damped hold of the last measured posture (or limp before any state)."""
        if self.last_state is None:
            self.fill_limp_command()
        else:
            self.hold_q[:] = self.last_state.q
            self.fill_hold_command(self.hold_q)

    def _publish_command(self, now_ns: int) -> None:
        c = self.command
        self.command_seq += 1
        c.utime = now_ns // 1000
        c.seq = self.command_seq
        c.state_seq = -1 if self.last_state is None else self.last_state.seq
        c.state_utime = -1 if self.last_state is None else self.last_state.utime
        # Re-enable a frozen robot only while our own inputs are healthy.
        c.reenable = 1 if (self.was_frozen and self.healthy) else 0
        self.tp.publish(transport.CH_COMMAND, c)

    def publish_status(self, now_ns: int, pacer, timing) -> None:
        st = self.status
        sv = self.supervisor
        st.utime = now_ns // 1000
        st.seq = self.tick_count
        st.tick = self.tick_count
        st.mode = int(sv.mode)
        st.mode_name = sv.mode.name
        st.faults = int(sv.faults.active)
        if sv.faults.active != self._status_faults:  # names only when they change (cost)
            self._status_faults = sv.faults.active
            st.fault_names = fault_names(sv.faults.active)
        st.period_ms = 0.0 if math.isnan(timing.period_ms) else timing.period_ms
        st.lateness_ms = timing.lateness_ms
        st.compute_ms = pacer.last_compute_ms
        st.compute_p99_ms = pacer.compute.p99() if len(pacer.compute) else 0.0
        st.deadline_misses = pacer.deadline_misses
        st.skipped_ticks = pacer.skipped_ticks
        st.rejected_messages = self.tp.rejected_total
        st.watchdog_freezes = self.watchdog_freezes
        st.state_age_ms = (-1.0 if self.last_state is None
                           else max(0.0, (now_ns - self.state_in.recv_ns) / 1e6))
        w = self.walker
        if self.plan_ref is not None:
            ph = w.plan.phase_at(w.t)
            st.phase, st.swing_leg = ph.name, ph.swing_leg
            st.step_progress = min(1.0, max(0.0, (w.t - ph.t0) / max(ph.t1 - ph.t0, 1e-9)))
        else:
            st.phase, st.swing_leg, st.step_progress = sv.mode.name.lower(), -1, 0.0
        st.speed = self.operator.speed
        st.controller = self.operator.spec.name
        st.distance = self.distance
        st.touchdown_target = self._swing_target if self._swing_leg >= 0 else self._zeros[:3]
        st.trunk_target = self._zeros[:3] if self.plan_ref is None else w.to_world(self.plan_ref.p_WB)
        st.steps = self.steps
        st.foothold_error = self.foothold_error
        st.goal_state = w.goal_state
        est = self.estimator.estimate if self.estimator.has_pose else None
        if w.command is not None and est is not None:
            goal, st.goal_distance, st.goal_yaw_error = w.goal_errors(est.p_WB, trunk_yaw(est.quat_WB))
            st.goal = goal
        else:
            st.goal, st.goal_distance, st.goal_yaw_error = self._zeros[:3], 0.0, 0.0
        st.walk_reason = w.reason
        st.replan_ms = w.replan_ms
        st.friction_ratio = self.friction_ratio
        self.tp.publish(transport.CH_STATUS, st)

    def _log_fault_edges(self, now_ns: int) -> None:
        """Log the faults that started and cleared this tick. One of QUIET_FAULTS (they come
        and go with the load or the terrain: DEADLINE, FRICTION) that starts again within
        FAULT_LOG_REPEAT_S of its last logged start is counted instead, its clear not logged
        either; the count goes with its next logged start. Every other edge is logged."""
        f, quiet = self.supervisor.faults, self._fault_log
        if not (f.started or f.cleared):  # the usual tick: nothing to look at
            return
        started = []
        for bit in Fault:
            if f.started & bit:
                last, skipped = quiet.get(bit, (None, 0))
                if bit & QUIET_FAULTS and last is not None and \
                        now_ns - last < FAULT_LOG_REPEAT_S * rate.NS_PER_S:
                    quiet[bit] = (last, skipped + 1)
                    continue
                quiet[bit] = (now_ns, 0)
                started.append(bit.name + (f" (started {skipped} more times unlogged)" if skipped else ""))
        if started:
            log.warning("fault started: %s", ",".join(started))
        cleared = [bit.name for bit in Fault if f.cleared & bit and quiet.get(bit, (None, 0))[1] == 0]
        if cleared:
            log.info("fault cleared: %s", ",".join(cleared))

    def step(self, pacer: rate.Pacer, wait_fn: rate.WaitFn) -> None:
        """One loop iteration without the process shell (signals, reload, sd_notify, GC):
        ``pacer.wait(wait_fn)``, :meth:`tick`, :meth:`publish_status`, ``pacer.tick_done()``.

        For callers that own the loop and the transport, e.g.
        ``lddaemon.harness.lockstep.lockstep_pair`` (simulator and daemon in one thread over memq://).
        """
        timing = pacer.wait(wait_fn)
        self.tick_and_report(time.monotonic_ns(), pacer, timing)
        pacer.tick_done()

    def tick_and_report(self, now_ns: int, pacer: rate.Pacer, timing: rate.TickTiming) -> None:
        """:meth:`tick` (command published) then :meth:`publish_status` with the pacer's timing."""
        self.tick(now_ns, overran=pacer.last_overran)
        try:
            self.publish_status(now_ns, pacer, timing)
        except Exception:  # noqa: BLE001 - reporting never kills the loop: CONTROL_ERROR next tick
            if not self._control_failed:
                log.exception("status report failed")
            self._control_failed = True


_UP = np.tile([0.0, 0.0, 1.0], (robot.NUM_LEGS, 1))  # ground normals without a height map
FAULT_LOG_REPEAT_S = 10.0  # [s] a quiet fault's start is logged at most once in this long
QUIET_FAULTS = Fault.DEADLINE | Fault.FRICTION


class _Signals:
    """Signal handlers only set flags; the loop acts on them."""

    def __init__(self):
        self.stop = threading.Event()
        self.reload = threading.Event()

    def install(self) -> None:
        if threading.current_thread() is not threading.main_thread():
            return
        signal.signal(signal.SIGTERM, lambda *_: self.stop.set())
        signal.signal(signal.SIGINT, lambda *_: self.stop.set())
        signal.signal(signal.SIGHUP, lambda *_: self.reload.set())


def run(cfgs: Configs | None = None, *, url: str | None = None, lockstep: bool = False,
        duration_s: float | None = None, stop_event: threading.Event | None = None,
        reload_event: threading.Event | None = None, notifier: Notifier | None = None,
        daemon_file: str = "daemon", overrides: dict | None = None) -> int:
    """Run the daemon until SIGTERM/SIGINT, ``stop_event`` or ``duration_s`` (loop time).

    Returns the process exit code (0 on a clean stop).
    """
    cfgs = cfgs or load_configs(daemon_file, overrides)
    d = cfgs.daemon
    for message in setup_realtime(d.realtime):
        log.warning("%s", message)
    tp = transport.Transport(url or transport.DEFAULT_URL)
    notifier = notifier or Notifier()
    daemon = Daemon(cfgs, tp, lockstep=lockstep, notifier=notifier)
    signals = _Signals()
    signals.install()
    stop = stop_event or signals.stop
    reload_flag = reload_event or signals.reload
    period_ns = int(round(d.period_s * rate.NS_PER_S))
    pacer = (rate.LockstepPacer(daemon.state_in, period_ns, timeout_s=max(0.1, 10 * d.period_s))
             if lockstep else rate.RateKeeper(period_ns))
    log.info("lddaemon running: %s, %s, controller %s, %s", tp.url,
             "lockstep" if lockstep else f"{1 / d.period_s:.0f} Hz", daemon.operator.spec.name,
             "stands up and walks by itself (behaviour.auto_walk)" if d.behaviour.auto_walk
             else "stands up by itself, then waits for START or GOTO (behaviour.auto_stand)"
             if d.behaviour.auto_stand else "waits for STAND, START or GOTO")
    # The planner thread holds the GIL while it plans; a short switch interval lets
    # the loop thread take it back within 0.5 ms instead of CPython's 5 ms.
    sys.setswitchinterval(PLANNER_SWITCH_INTERVAL_S)
    rate.gc_freeze_after_startup()
    loop_t = 0.0
    try:
        while not (stop.is_set() or signals.stop.is_set()):
            timing = pacer.wait(tp.drain)
            now_ns = time.monotonic_ns()
            if timing.timed_out:
                # Lockstep: the simulator steps only on our command. Until it has been
                # silent for LOCKSTEP_STALE_S of wall time, resend the last command (it
                # may have been lost) instead of running a tick: control time must not
                # advance without a state, or runs would depend on the machine's load.
                silent_s = (now_ns - daemon.state_in.recv_ns) / rate.NS_PER_S
                if daemon.last_state is not None and silent_s < LOCKSTEP_STALE_S:
                    tp.publish(transport.CH_COMMAND, daemon.command)
                    continue
            elif lockstep and daemon.take_repeated_state():
                tp.publish(transport.CH_COMMAND, daemon.command)  # the simulator re-asked
                continue
            if reload_flag.is_set():
                reload_flag.clear()
                notifier.reloading()
                try:
                    daemon.reload(load_configs(daemon_file, overrides))
                except configlib.ConfigError as e:
                    log.error("reload refused: %s", e)
                notifier.ready("reloaded")
            daemon.tick_and_report(now_ns, pacer, timing)
            if daemon.healthy:
                notifier.watchdog()
            if daemon.tick_count % 100 == 0:
                notifier.status(f"{daemon.supervisor.mode.name} {daemon.operator.spec.name} "
                                f"faults={fault_names(daemon.supervisor.faults.active) or '-'} "
                                f"compute_p99={pacer.compute.p99():.2f}ms")
            pacer.tick_done()
            rate.collect_in_slack(pacer.remaining_ns())
            loop_t += d.period_s
            if duration_s is not None and loop_t >= duration_s:
                break
    finally:
        notifier.stopping("stopping: publishing the safe command")
        daemon.fill_safe_command()
        daemon._publish_command(time.monotonic_ns())
        daemon.close()
        log.info("stopped after %d ticks; safe command published", daemon.tick_count)
        tp.close()
    return 0
