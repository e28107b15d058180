"""Measuring a walk from outside the controller: simulator truth + daemon status.

Used by the demo, the end-to-end tests and the Table I runs. It reads
``SIM_TRUTH``, which only the simulator publishes: this module is evaluation
tooling and is never imported by the daemon (tests/test_architecture.py).

Metrics (all from truth unless named):

* ``distance_m``: trunk x travelled from the first WALKING status to the end;
* ``mean_speed_mps``: that distance over the walking time (simulated clock);
* ``falls``: times the simulator reported the trunk or a knee on the ground,
  or the daemon latched FALL;
* ``foothold_error_mm``: mean distance at touch-down between the swing foot
  (truth, 30 ms after the planned touch-down so the foot has settled) and its
  planned foothold (``daemon_status_t.touchdown_target``) in W, as in Table I;
  it includes the drift of the whole robot from its world plan;
* ``foothold_error_trunk_mm``: the same with both sides taken relative to the
  trunk (truth trunk vs ``daemon_status_t.trunk_target``): how well the leg
  put the foot where the plan wanted it relative to the body;
* ``cycles``: completed crawl cycles (four touch-downs each);
* timing and fault counters from the last daemon status; ``faults_seen``: every fault
  any status showed (names, comma separated);
* for a walk to a goal (``run_lockstep_walk(goal=...)`` or ``velocity=...``):
  ``reached`` (the daemon reported GOAL_REACHED), ``final_position_error_m``
  and ``final_yaw_error_deg`` (truth trunk against the goal, or against the
  pose the commanded twist leads to from the truth pose when it was sent);
  ``final_yaw_deg`` always;
* ``walk_ended`` (the daemon ended the walk: BALANCING after the course, or
  STANDING_UP/SITTING/LIMP after an aborted one), ``sim_time_s``, and where
  the robot ended: ``final_trunk_x_m``, ``final_trunk_y_m`` and ``final_feet_x_m``
  (truth, W, legs FL, FR, HL, HR).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path

import ldlcm
import numpy as np

from lddaemon.core import protocol, robot, transport
from lddaemon.daemon.supervisor import fault_names
from lddaemon.daemon.walk_command import integrate_twist
from lddaemon.estimation.falls import tilt_deg
from lddaemon.model.model_error import ModelError
from lddaemon.telemetry.footholds import TouchdownJudge

WALKING_MODES = (ldlcm.daemon_status_t.WALKING, ldlcm.daemon_status_t.STOPPING)
WALK_OVER_MODES = (ldlcm.daemon_status_t.BALANCING, ldlcm.daemon_status_t.SITTING,
                   ldlcm.daemon_status_t.LIMP, ldlcm.daemon_status_t.STANDING_UP)
LINK_FAULTS = ldlcm.daemon_status_t.LINK_DEGRADED | ldlcm.daemon_status_t.LINK_LOST

@dataclass
class WalkMonitor:
    """Subscribes to SIM_TRUTH and LD_STATUS and accumulates walk metrics."""

    tp: transport.Transport
    truth: ldlcm.sim_truth_t | None = None
    status: ldlcm.daemon_status_t | None = None
    walk_t0: float | None = None
    walk_x0: float = 0.0
    walk_t1: float | None = None
    walk_x1: float = 0.0
    walked: bool = False  # walking started and then ended
    falls: int = 0
    errors_m: list[float] = field(default_factory=list)
    trunk_errors_m: list[float] = field(default_factory=list)
    # Touch-downs measured on truth (lddaemon/telemetry/footholds.py, shared with the dashboards).
    _judge: TouchdownJudge = field(default_factory=TouchdownJudge)
    _fallen: bool = False
    fall_t: float | None = None  # [s] sim time of the first fall
    _truth_fallen: bool = False
    _fall_latched: bool = False
    _first_x: float | None = None
    goal: np.ndarray | None = None  # (x, y, yaw) [m, rad] in W the walk is sent to
    # For figures: (leg, planned foothold (3,), truth foot (3,)) per touch-down, and the
    # truth trunk xy while walking (every truth message).
    touchdowns: list = field(default_factory=list)
    trunk_path: list = field(default_factory=list)
    faults_seen: int = 0  # union of daemon_status_t.faults over the run

    def __post_init__(self):
        self.tp.subscribe(transport.CH_SIM_TRUTH, ldlcm.sim_truth_t, on_message=self._on_truth)
        self.tp.subscribe(transport.CH_STATUS, ldlcm.daemon_status_t, on_message=self._on_status)

    def _count_fall(self) -> None:
        """A fall is a rising edge of (simulator sees a fall) or (daemon latched FALL)."""
        fallen = self._truth_fallen or self._fall_latched
        if fallen and not self._fallen:
            self.falls += 1
            if self.fall_t is None:
                self.fall_t = self.t
        self._fallen = fallen

    @property
    def t(self) -> float:
        return 0.0 if self.truth is None else self.truth.utime * 1e-6

    def _on_truth(self, m: ldlcm.sim_truth_t) -> None:
        self.truth = m
        if self._first_x is None:
            self._first_x = m.qpos[0]
        self._truth_fallen = bool(m.fallen)
        self._count_fall()
        p_WB = np.asarray(m.qpos[robot.QPOS_P_WB])
        for td in self._judge.on_truth(m.utime * 1e-6, np.asarray(m.p_WF), p_WB):
            self.errors_m.append(td.error_m)
            self.touchdowns.append((td.leg, td.target, td.foot))
            self.trunk_errors_m.append(td.trunk_error_m)
        if self.walk_t0 is not None and self.walk_t1 is None:
            self.walk_x1 = m.qpos[0]
            self.trunk_path.append((m.qpos[0], m.qpos[1]))

    def _on_status(self, s: ldlcm.daemon_status_t) -> None:
        self.status = s
        walking = s.mode in WALKING_MODES
        if walking and self.walk_t0 is None and self.truth is not None:
            self.walk_t0, self.walk_x0 = self.t, self.truth.qpos[0]
        # The walk is over when the daemon is done with it; SAFE alone is not the end
        # (a short stall resumes the walk where it was), nor is a walk held for the link
        # (LINK_DEGRADED / LINK_LOST: it goes on when the link is good again).
        if s.mode in WALK_OVER_MODES and not s.faults & LINK_FAULTS and self.walk_t0 is not None \
                and self.walk_t1 is None:
            self.walk_t1 = self.t
            self.walked = True
        self.faults_seen |= s.faults
        self._fall_latched = bool(s.faults & ldlcm.daemon_status_t.FALL)
        self._count_fall()
        self._judge.on_status(self.t, s.swing_leg, s.touchdown_target, s.trunk_target)

    @property
    def distance(self) -> float:
        """Truth trunk x [m] travelled since the walk began (to its end): ``distance_m``."""
        return 0.0 if self.walk_t0 is None else float(self.walk_x1 - self.walk_x0)

    def truth_yaw(self) -> float:
        """Yaw [rad] of the truth trunk (MuJoCo quaternion w, x, y, z in qpos[3:7])."""
        w, x, y, z = self.truth.qpos[3:7]
        return math.atan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))

    def _goal_summary(self) -> dict:
        if self.goal is None:
            return {}
        s, q = self.status, self.truth
        e = float(np.hypot(q.qpos[0] - self.goal[0], q.qpos[1] - self.goal[1])) if q else None
        dyaw = (self.goal[2] - self.truth_yaw() + math.pi) % (2 * math.pi) - math.pi if q else None
        return {"goal": [round(float(g), 4) for g in self.goal],
                "reached": bool(s is not None and s.goal_state == ldlcm.daemon_status_t.GOAL_REACHED),
                "final_position_error_m": None if e is None else round(e, 4),
                "final_yaw_error_deg": None if dyaw is None else round(abs(math.degrees(dyaw)), 2),
                "walk_reason": s.walk_reason if s else ""}

    def summary(self, controller: str) -> dict:
        """The walk's metrics as a JSON-ready dict."""
        t1 = self.walk_t1 if self.walk_t1 is not None else self.t
        walk_time = 0.0 if self.walk_t0 is None else max(t1 - self.walk_t0, 0.0)
        s = self.status
        return {
            "controller": controller,
            "distance_m": round(self.distance, 4),
            "mean_speed_mps": round(self.distance / walk_time, 4) if walk_time > 0 else 0.0,
            "walk_time_s": round(float(walk_time), 3),
            "falls": int(self.falls),
            "cycles": int(s.steps // robot.NUM_LEGS) if s else 0,
            "steps": int(s.steps) if s else 0,
            "foothold_error_mm": round(1e3 * float(np.mean(self.errors_m)), 2) if self.errors_m else None,
            "foothold_error_trunk_mm": (round(1e3 * float(np.mean(self.trunk_errors_m)), 2)
                                        if self.trunk_errors_m else None),
            "foothold_error_estimated_mm": (round(1e3 * s.foothold_error, 2)
                                            if s and s.foothold_error >= 0 else None),
            "deadline_misses": int(s.deadline_misses) if s else 0,
            "cycle_compute_p99_ms": round(float(s.compute_p99_ms), 3) if s else None,
            "watchdog_freezes": int(s.watchdog_freezes) if s else 0,
            "rejected_messages": int(s.rejected_messages) if s else 0,
            "final_mode": s.mode_name if s else "none",
            "final_faults": s.fault_names if s else "",
            "faults_seen": fault_names(self.faults_seen),
            # Where the robot ended (truth, last SIM_TRUTH): for pass criteria such as
            # "all four feet beyond the obstacle" (tools/table1.py).
            "final_yaw_deg": round(math.degrees(self.truth_yaw()), 2) if self.truth else None,
            **self._goal_summary(),
            "walk_ended": bool(self.walked),
            "sim_time_s": round(self.t, 3),
            "final_trunk_x_m": round(float(self.truth.qpos[0]), 4) if self.truth else None,
            "final_trunk_y_m": round(float(self.truth.qpos[1]), 4) if self.truth else None,
            "final_feet_x_m": ([round(float(p[0]), 4) for p in self.truth.p_WF]
                               if self.truth else None),
        }


def run_lockstep_walk(controller: str, scenario: str = "flat", distance_m: float = 2.0,
                      speed_mps: float = 0.08, url: str = transport.DEFAULT_URL, seed: int = 0,
                      scenario_overrides: dict | None = None, max_sim_s: float | None = None,
                      stop_when_fallen: bool = True, planner_overrides: dict | None = None,
                      goal: tuple[float, float, float] | None = None,
                      velocity: tuple[float, float, float, float] | None = None,
                      recording=None, model_error: dict | None = None,
                      controller_overrides: dict | None = None, sim_overrides: dict | None = None) -> dict:
    """Stand up and walk with ``controller`` on ``scenario``, in lockstep.

    The walk: ``distance_m`` straight ahead (the daemon's automatic walk); or,
    with ``goal`` (x [m], y [m], yaw [deg]) in W, a GOTO sent on LD_OPERATOR
    once the robot balances; or, with ``velocity`` (vx, vy [m/s], wz [rad/s],
    duration [s]), a VELOCITY command likewise. Returns
    :meth:`WalkMonitor.summary`. With a udpm ``url``: the real entry points
    (``sim_robot.main.run`` and ``lddaemon.daemon.app.run``) in two threads
    talking LCM, as the two processes do; reproducible for a seed on a quiet
    machine, but under heavy load a run can take another path (the daemon's
    wall-clock fallbacks, docs/planning.md). With ``memq://``: the simulator and
    the daemon in this one thread on one transport
    (:func:`lddaemon.harness.lockstep.lockstep_pair`), bit-reproducible for a
    seed whatever the load. ``planner_overrides``: dotted keys of
    config/planner.yaml, e.g. ``{"swing_clearance": 0.05}``. ``recording``: a path
    for a rerun recording of the run with the dashboards (``tools/record_run.py``).
    ``model_error``: the daemon's model deliberately wrong, the simulator true: the bounds of
    :class:`lddaemon.model.model_error.ModelError` (``mass``, ``com_m``, ``drive``), drawn
    with the run's ``seed`` unless the dict names its own. ``controller_overrides``: keys of
    config/controller.yaml, e.g. ``{"k_F": 0.2}``. Over
    memq the summary has ``failure``, why the run ended
    (:func:`lddaemon.harness.failures.classify`, from the simulator's contacts), and
    ``impact``, the peaks after the first unexpected contact
    (:func:`lddaemon.harness.impacts.impact_summary`).
    ``sim_overrides``: dotted keys of config/sim.yaml for the simulator, e.g. ``{"pushes":
    [...]}``; over memq, with pushes, the summary has ``push_start_s`` (when each started,
    None if it never did).
    """
    import dataclasses
    import threading

    from lddaemon.control.controllers import ControllerConfig
    from lddaemon.core import config as configlib
    from lddaemon.daemon import app
    from lddaemon.harness.failures import ContactLog, classify
    from lddaemon.harness.impacts import ImpactLog, impact_summary
    from lddaemon.harness.lockstep import lockstep_pair
    from lddaemon.planning.params import PlannerConfig
    from sim_robot import main as sim_main
    from sim_robot.sim_config import SimConfig

    sent_walk = goal is not None or velocity is not None
    cfgs = walk_configs(controller, distance_m, speed_mps, auto_walk=not sent_walk)
    if planner_overrides:
        cfgs = dataclasses.replace(cfgs, planner=configlib.load(PlannerConfig, "planner", planner_overrides))
    if controller_overrides:
        cfgs = dataclasses.replace(cfgs, controller=configlib.load(ControllerConfig, "controller",
                                                                   controller_overrides))
    if model_error:
        cfgs = dataclasses.replace(cfgs, model_error=model_error_of(model_error, seed))
    sim_cfg = configlib.load(SimConfig, "sim", sim_overrides) if sim_overrides else None
    if max_sim_s is None:
        max_sim_s = walk_time_bound(distance_m, speed_mps, goal, velocity)
    tp = transport.Transport(url)
    monitor = WalkMonitor(tp)
    sender = WalkSender(tp, monitor, goal, velocity, cfgs.daemon.behaviour.balance_s) if sent_walk else None
    recorder = None
    if recording is not None:
        from lddaemon.telemetry.recorder import TelemetryRecorder

        recorder = TelemetryRecorder(tp, Path(recording))

    def poll() -> bool:
        """True when the run is over: the walk ended (and the robot stood on for
        AFTER_WALK_S, so that a fall at the very end is counted) or it fell."""
        if recorder is not None:
            recorder.poll()
        if sender is not None:
            sender.poll()
        if stop_when_fallen and monitor.falls > 0:
            return True
        return monitor.walked and monitor.t >= monitor.walk_t1 + AFTER_WALK_S

    if url.startswith("memq://"):
        contacts = ContactLog()  # the simulator is in this thread: its contacts, for the cause
        impacts = ImpactLog()
        sims = []  # and its pushes

        def look(pair) -> None:
            contacts.sample(pair.runner.sim)
            if not sims:
                sims.append(pair.runner.sim)
        try:
            for _ in lockstep_pair(tp, cfgs, scenario=scenario, duration_s=max_sim_s, seed=seed,
                                   config=sim_cfg, scenario_overrides=scenario_overrides,
                                   on_period=look, on_tick=impacts.sample):
                if poll():
                    break
        finally:
            if recorder is not None:
                recorder.close()
            tp.close()
        summary = monitor.summary(controller)
        summary["failure"] = classify(contacts.events, monitor.fall_t, summary)
        summary["impact"] = impact_summary(contacts.events, impacts)
        if sims and sims[0].pushes is not None:
            summary["push_start_s"] = sims[0].pushes.started_s
        return summary
    stop = threading.Event()
    sim = threading.Thread(target=sim_main.run, name="sim_robot", kwargs=dict(
        scenario=scenario, clock="lockstep", url=url, duration_s=max_sim_s, seed=seed,
        stop_event=stop, scenario_overrides=scenario_overrides, config=sim_cfg))
    daemon = threading.Thread(target=app.run, name="lddaemon", kwargs=dict(
        cfgs=cfgs, url=url, lockstep=True, stop_event=stop))
    sim.start()
    daemon.start()
    try:
        while sim.is_alive():
            tp.drain(0.05)
            if poll():
                break
    finally:
        stop.set()
        sim.join(10)
        daemon.join(10)
        tp.drain(0.0)
        if recorder is not None:
            recorder.close()
        tp.close()
    return monitor.summary(controller)


def walk_configs(controller: str, distance_m: float, speed_mps: float, auto_walk: bool = True):
    """The daemon's configuration for a harness walk: ``controller``, and (``auto_walk``) the
    daemon's own walk of ``distance_m`` straight ahead at ``speed_mps``."""
    from lddaemon.daemon.config import load_configs

    return load_configs("daemon", {"behaviour.auto_walk": auto_walk, "controller": controller,
                                   "behaviour.walk_distance_m": distance_m,
                                   "behaviour.speed_mps": speed_mps})


def model_error_of(bounds: dict, seed: int):
    """:class:`~lddaemon.model.model_error.ModelError` of ``bounds`` (``mass``, ``com_m``,
    ``drive``, optionally ``seed``; else ``seed``), ValueError naming what is wrong."""
    known = {"mass", "com_m", "drive", "seed"}
    if set(bounds) - known:
        raise ValueError(f"model_error: unknown keys {sorted(set(bounds) - known)} (known: {sorted(known)})")
    return ModelError(**{"seed": seed, **bounds})


# [s] of simulated time a run goes on after the walk ended, standing (falls count).
AFTER_WALK_S = 1.0
# Simulated time allowed for a walk: stand-up and balance, the walk at half its
# speed, turning at TURN_BOUND_DEG_S [deg/s] (the crawl turns ~8 deg per pair).
STARTUP_S = 6.0
TURN_BOUND_DEG_S = 5.0


def walk_time_bound(distance_m: float, speed_mps: float, goal, velocity) -> float:
    """Simulated time [s] a run is allowed, from stand-up to AFTER_WALK_S after the walk:
    for ``distance_m`` straight ahead, a ``goal`` (x [m], y [m], yaw [deg]) in W reached
    from near the origin (every shipped scenario starts there), or a ``velocity``
    (vx, vy, wz, duration [s]); the walk at half ``speed_mps``, turns at TURN_BOUND_DEG_S."""
    if velocity is not None:
        return STARTUP_S + 1.5 * velocity[3] + 10.0
    if goal is None:
        return STARTUP_S + 1.5 * distance_m / speed_mps + AFTER_WALK_S
    turn = abs(goal[2]) + 180.0  # facing the goal and back: at most this much turning
    return STARTUP_S + 2.0 * math.hypot(goal[0], goal[1]) / speed_mps + turn / TURN_BOUND_DEG_S + AFTER_WALK_S


class WalkSender:
    """Sends a GOTO or VELOCITY once the robot has balanced for ``balance_s`` [s] (truth
    clock), and gives the monitor the goal in W (a twist's end pose from the truth trunk).
    The command's seq is the wall clock in microseconds, as ``lddaemon ctl``'s (the
    daemon's operator rule: a sender after another one must number later)."""

    def __init__(self, tp: transport.Transport, monitor: WalkMonitor, goal, velocity, balance_s: float):
        self.tp, self.monitor = tp, monitor
        self.goal, self.velocity, self.balance_s = goal, velocity, balance_s
        self._balancing_since: float | None = None
        self.sent = False

    def poll(self) -> None:
        m = self.monitor
        if self.sent or m.status is None or m.truth is None:
            return
        if m.status.mode != ldlcm.daemon_status_t.BALANCING:
            self._balancing_since = None
            return
        if self._balancing_since is None:
            self._balancing_since = m.t
        if m.t - self._balancing_since < self.balance_s:
            return
        self.send()

    def send(self) -> None:
        """Send now, whatever the mode (:meth:`poll` waits for the balance first); needs a
        truth message for a VELOCITY's end pose."""
        m = self.monitor
        c = ldlcm.operator_command_t()
        c.seq, c.utime = protocol.next_operator_seq(0), 0
        c.twist, c.pose = [0.0] * 3, [0.0] * 3
        if self.goal is not None:
            c.command = c.GOTO
            c.pose = [float(self.goal[0]), float(self.goal[1]), math.radians(self.goal[2])]
            m.goal = np.array(c.pose)
        else:
            vx, vy, wz, duration = self.velocity
            c.command, c.twist, c.duration = c.VELOCITY, [float(vx), float(vy), float(wz)], float(duration)
            start = (m.truth.qpos[0], m.truth.qpos[1], m.truth_yaw())
            m.goal = integrate_twist(start, c.twist, duration)
        self.tp.publish(transport.CH_OPERATOR, c)
        self.sent = True


def goal_walk_in_process(cfgs, scenario: str, goal, seed: int = 0, max_sim_s: float = 90.0):
    """A walk to ``goal`` (x [m], y [m], yaw [deg]) in lockstep over memq://, simulator and
    daemon in this process (``cfgs``: ``lddaemon.daemon.config.Configs``, auto-walk off): the GOTO is sent
    once the robot has balanced for a second. Returns ``(daemon, monitor)`` once the walk
    ended, the robot fell or ``max_sim_s`` of simulated time passed, for tools that look
    into the daemon (replanning times) or the monitor (touch-downs, trunk path)."""
    from lddaemon.harness.lockstep import LockstepPair

    tp = transport.Transport("memq://")
    monitor = WalkMonitor(tp)
    sender = WalkSender(tp, monitor, tuple(goal), None, balance_s=1.0)
    pair = LockstepPair(tp, cfgs, scenario, seed=seed)
    try:
        while pair.runner.sim.t < max_sim_s and not monitor.walked and not monitor.falls:
            pair.period()
            sender.poll()
        pair.finish()
    finally:
        tp.close()
    return pair.daemon, monitor


def link_change_walk(controller: str, sim_overrides: dict, seed: int = 0, onset_s: float = 1.0,
                     run_s: float = 6.0, distance_m: float = 2.0, speed_mps: float = 0.08,
                     change_s: float | None = None, operator: str | None = None) -> dict:
    """A walk on flat ground whose radio changes while it walks, in lockstep over memq://.

    The robot stands up and walks ``distance_m`` straight ahead (the automatic walk); once it
    has walked ``onset_s`` [s], the simulated link becomes that of config/sim.yaml with
    ``sim_overrides`` (dotted keys, as run_lockstep_walk's; only ``link`` is taken, e.g.
    ``{"link.to_robot.loss": 0.6}``: :meth:`sim_robot.main.SimRunner.set_link`); the run ends
    ``run_s`` [s] later, or at a fall. ``change_s``: the link is the configured one again this
    long [s] after the onset (an outage: ``{"link.to_host.loss": 0.999999}``), None: for good.
    ``operator``: an operator command sent at the onset too (an ``operator_command_t``
    constant's name, e.g. ``"ESTOP"``).
    Returns :meth:`WalkMonitor.summary` (the run is not ended by the walk stopping) and, from
    the onset on: ``distance_after_onset_m`` (truth trunk x), ``max_tilt_after_onset_deg``
    (the truth trunk's largest angle from upright), ``link_fault_after_s`` (first
    status with LINK_DEGRADED or LINK_LOST; None if none), ``stopped_walking_after_s`` (first
    status in a mode that ends a walk, WALK_OVER_MODES: not SAFE, a stall resumes; None if
    none), ``modes_after_onset`` (every mode shown, in order of first appearance) and
    ``walking_at_end``; all times simulated.
    """
    from lddaemon.core import config as configlib
    from lddaemon.harness.lockstep import LockstepPair
    from sim_robot.sim_config import SimConfig

    cfgs = walk_configs(controller, distance_m, speed_mps)
    link = configlib.load(SimConfig, "sim", sim_overrides).link
    tp = transport.Transport("memq://")
    monitor = WalkMonitor(tp)
    pair = LockstepPair(tp, cfgs, "flat", seed=seed)
    base = pair.runner.cfg.link
    onset_t = onset_x = None
    link_fault_t = stopped_t = None
    modes: list[str] = []
    tilt = 0.0
    try:
        while pair.runner.sim.t < walk_time_bound(distance_m, speed_mps, None, None) and not monitor.falls:
            pair.period()
            if onset_t is None:
                if monitor.walk_t0 is not None and monitor.t - monitor.walk_t0 >= onset_s:
                    pair.runner.set_link(link)
                    onset_t, onset_x = monitor.t, monitor.truth.qpos[0]
                    if operator is not None:
                        cmd = ldlcm.operator_command_t()
                        cmd.seq, cmd.command = protocol.next_operator_seq(0), getattr(cmd, operator)
                        tp.publish(transport.CH_OPERATOR, cmd)
                continue
            if change_s is not None and link is not base and monitor.t - onset_t >= change_s - 1e-9:
                pair.runner.set_link(base)
                link = base
            quat = robot.quat_wxyz_to_xyzw(np.asarray(monitor.truth.qpos[robot.QPOS_QUAT_WB]))
            tilt = max(tilt, tilt_deg(robot.rotation_from_quat_xyzw(quat)))
            s = monitor.status
            if s.mode_name not in modes:
                modes.append(s.mode_name)
            if link_fault_t is None and s.faults & LINK_FAULTS:
                link_fault_t = monitor.t
            if stopped_t is None and s.mode in WALK_OVER_MODES:
                stopped_t = monitor.t
            if monitor.t - onset_t >= run_s:
                break
        pair.finish()
    finally:
        tp.close()
    out = monitor.summary(controller)
    if onset_t is None:
        raise RuntimeError(f"{controller} seed {seed}: the walk never went on for {onset_s} s")
    out.update(distance_after_onset_m=round(float(monitor.truth.qpos[0] - onset_x), 4),
               max_tilt_after_onset_deg=round(tilt, 2),
               link_fault_after_s=None if link_fault_t is None else round(link_fault_t - onset_t, 3),
               stopped_walking_after_s=None if stopped_t is None else round(stopped_t - onset_t, 3),
               modes_after_onset=modes, walking_at_end=monitor.status.mode in WALKING_MODES)
    return out
