"""The lddaemon process: the loop and its tick, wiring the daemon's collaborators to LCM and a clock.

One :class:`Daemon` tick (10 ms) reads top to bottom::

    observe   HealthMonitor (health.py): the newest LD_STATE / LD_MOCAP / LD_HEIGHTMAP
              (the pacer drained LCM while waiting), the trunk estimate, the faults
    decide    Supervisor (supervisor.py): the mode, from the faults, the operator's
              requests (operator.py) and the progress of the mode's motion
    control   Behaviour (behaviour.py): the mode's reference (stand-up and sit-down:
              standup.py; the walk: walking.py) -> WholeBodyController (ID eq. 4,
              lambda eq. 7, mapping of eqs. 6 and 9) -> CommandWriter (command.py)
    publish   LD_COMMAND (command.py), the fault edges to the log (fault_log.py), and
              after the tick LD_STATUS (status.py)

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
from dataclasses import replace

import ldlcm
import numpy as np

from lddaemon.control.controllers import ControllerSpec
from lddaemon.control.whole_body import WholeBodyController, WholeBodyReference
from lddaemon.core import config as configlib
from lddaemon.core import protocol, robot, transport
from lddaemon.daemon import rate, slow_ticks
from lddaemon.daemon.behaviour import Behaviour
from lddaemon.daemon.command import CommandWriter
from lddaemon.daemon.config import Configs, load_configs
from lddaemon.daemon.fault_log import FaultLog
from lddaemon.daemon.health import HealthMonitor, Observation, StreamRules
from lddaemon.daemon.link import LinkQuality
from lddaemon.daemon.operator import OperatorDesk
from lddaemon.daemon.realtime import setup_realtime
from lddaemon.daemon.sdnotify import Notifier
from lddaemon.daemon.standup import PostureMove
from lddaemon.daemon.status import StatusReport
from lddaemon.daemon.supervisor import Fault, Mode, Requests, Supervisor, fault_names
from lddaemon.daemon.walking import Walker
from lddaemon.estimation.estimator import TrunkEstimator
from lddaemon.estimation.falls import FallDetector
from lddaemon.model.rigid_body import RigidBodyModel

log = logging.getLogger("lddaemon")

# Lockstep: wall time without a robot state after which it counts as stale [s].
LOCKSTEP_STALE_S = 2.0
LOCKSTEP_SESSION = 1  # the session id of a lockstep daemon (reproducible runs)
PLANNER_SWITCH_INTERVAL_S = 0.0005  # [s] GIL hand-over to the loop from other threads


class Daemon:
    """One control tick at a time; see the module docstring.

    ``lockstep``: ticks are paced by robot states (the simulator waits for our
    command); all control timing then runs on the robot clock, so a run is
    reproducible.
    """

    def __init__(self, cfgs: Configs, tp: transport.Transport, lockstep: bool = False,
                 notifier: Notifier | None = None):
        self.cfgs = cfgs
        d, b = cfgs.daemon, cfgs.daemon.behaviour
        self.notifier = notifier or Notifier()
        self.period = d.period_s
        streams = StreamRules(self.period)  # one robot; numbers and time stamps advance (docs/lcm.md)
        self.state_in = tp.subscribe(transport.CH_STATE, ldlcm.robot_state_t, protocol.validate_robot_state,
                                     guard=streams.state)
        mocap_in = tp.subscribe(transport.CH_MOCAP, ldlcm.mocap_t, protocol.validate_mocap,
                                guard=streams.mocap)
        heightmap_in = tp.subscribe(transport.CH_HEIGHTMAP, ldlcm.heightmap_t, protocol.validate_heightmap,
                                    guard=streams.heightmap, max_rate_hz=protocol.HEIGHTMAP_MAX_RATE_HZ)
        self.requests = Requests()
        robot_cfg, wrong = cfgs.robot, None
        if cfgs.model_error is not None and not cfgs.model_error.is_zero:
            wrong = cfgs.model_error.draw(robot.NUM_BODIES)
            robot_cfg = wrong.robot_config(cfgs.robot)
            log.warning("the controller's model is deliberately wrong: %s", cfgs.model_error.describe())
        self.model = RigidBodyModel(robot_cfg, wrong)
        self.estimator = TrunkEstimator(d.estimator)
        self.wbc = WholeBodyController(self.model, robot_cfg, cfgs.controller)
        self.supervisor = Supervisor(auto_stand=b.auto_stand, auto_walk=b.auto_walk,
                                     sit_after_walk=b.sit_after_walk, balance_s=b.balance_s,
                                     limp_after_s=d.safety.limp_after_s, resume_s=d.safety.resume_within_s)
        self.walker = Walker(cfgs.planner, self.period,
                             (b.goal_tolerance_m, math.radians(b.goal_tolerance_deg)), wait=lockstep)
        self.operator = OperatorDesk(tp, self.requests, self.wbc, self.walker, self.supervisor,
                                     self.estimator, ControllerSpec.parse(d.controller), b)
        tp.subscribe(transport.CH_OPERATOR, ldlcm.operator_command_t, protocol.validate_operator_command,
                     on_message=self.operator.on_command, guard=self.operator.admit)
        # This daemon's session (docs/lcm.md, "Who may move the robot"), in every command;
        # fixed in lockstep so that a run is reproducible to the byte.
        self.session = LOCKSTEP_SESSION if lockstep else protocol.new_id()
        self.health = HealthMonitor(tp, self.state_in, mocap_in, heightmap_in, self.estimator, self.model,
                                    self.wbc, self.supervisor, FallDetector(d.fall, self.model.total_mass),
                                    d.safety, LinkQuality(d.link, self.period), lockstep, self.session,
                                    streams)
        self.command = CommandWriter(tp, d.safety, self.wbc.tau_limit, self.session)
        posture = PostureMove(cfgs.planner, b, ControllerSpec.parse(d.standup_controller), self.period)
        self.behaviour = Behaviour(self.model, self.walker, posture, self.operator, self.command,
                                   self.supervisor)
        self.status = StatusReport(tp, self.supervisor, self.health, self.estimator, self.behaviour,
                                   self.walker, self.operator)
        self.fault_log = FaultLog()
        self.tick_count = 0
        self._control_failed = False
        self.ready_sent = False
        self.healthy = False
        self.q_pin = np.zeros(robot.NQ)  # the measured state in Pinocchio's order
        self.v_pin = np.zeros(robot.NV)

    def reload(self, cfgs: Configs) -> None:
        """SIGHUP: new gains and planner parameters; takes effect at the next plan."""
        self.cfgs = replace(self.cfgs, controller=cfgs.controller, planner=cfgs.planner)
        self.wbc.set_config(cfgs.controller)
        self.walker.cfg = cfgs.planner
        log.info("reloaded controller and planner parameters")

    # --- one tick -------------------------------------------------------------------

    def tick(self, now_ns: int, overran: bool = False) -> None:
        """Run one control tick at host time ``now_ns`` (monotonic) and publish its command.

        ``overran``: the previous tick ran past its deadline (DEADLINE fault).
        """
        self.tick_count += 1
        plan_ref = self.behaviour.plan_ref  # the last tick's
        obs = self.health.observe(now_ns, overran=overran, control_failed=self._control_failed,
                                  sent_seq=self.command.seq,
                                  R_WB_plan=None if plan_ref is None else plan_ref.R_WB)
        try:
            was = self.supervisor.mode
            mode = self._decide(was, obs)
            self._control(mode, was, obs)
            self._control_failed = False
        except Exception:  # noqa: BLE001 - a tick never kills the loop: safe command, fault
            if not self._control_failed:
                log.exception("control step failed; holding posture")
            # The fault enters the fault set at the next tick, through the supervisor like
            # every other fault (so its edges are logged); this tick already holds.
            self._control_failed = True
            self.supervisor.force(Mode.SAFE)
            self.command.fill_safe(self.health.last_state)
        self._log_ignored_requests()
        self.operator.answer_requests()  # what this tick did with START / STOP / STAND / RESET / ESTOP
        self.requests.clear()  # consumed by this tick
        self.fault_log.log_edges(self.supervisor.faults, now_ns)
        self.healthy = not (self.supervisor.faults.active & (Fault.STALE_STATE | Fault.CONTROL_ERROR))
        self._publish_command(now_ns)
        if not self.ready_sent and obs.state is not None:
            self.ready_sent = True
            self.notifier.ready("first robot state received")
            log.info("robot state received: ready")

    def _decide(self, was: Mode, obs: Observation) -> Mode:
        """The supervisor's mode for this tick (``was``: the last tick's), from the faults
        observed, the operator's requests and the progress of the last tick's motion."""
        sv = self.supervisor
        if self.operator.pending_walk is not None and was == Mode.BALANCING:
            self.requests.start = True  # a GOTO / VELOCITY sent before the robot stood
        progress = self.behaviour.progress(was, obs.est, obs.robot_seen, self.health.heightmap)
        mode = sv.step(self.period, obs.faults, self.requests, robot_seen=obs.robot_seen, **progress)
        if mode != was:
            log.info("mode %s -> %s", was.name, mode.name)
        return mode

    def _control(self, mode: Mode, was: Mode, obs: Observation) -> None:
        """The command for ``mode`` (``was``: the mode of the last tick): LIMP, SAFE's
        landing then damped hold, or the mode's reference through the whole-body controller."""
        est = obs.est
        if est is None or mode in (Mode.WAITING, Mode.LIMP):
            self.command.fill_limp()
            return
        frozen = bool(obs.faults & Fault.ROBOT_FROZEN)
        if mode == Mode.SAFE:
            sv = self.supervisor
            # A stale state, a VICON outage or an e-stop during a walk: the swing foot is
            # set down on the plan before any hold (F28; the damped hold mid-swing tipped
            # a robot on three legs).
            ref = self.behaviour.landing(sv.entered, frozen) if sv.landing() else None
            if ref is not None:
                self.model.update(*self.behaviour.ref_state)  # the plan's state: not the robot's
                self._servo(ref, self.operator.spec)
                self._update_model(est)  # the measured one again, for the next tick's observers
                self.command.hold_here()  # the damped hold after it holds where it landed
                return
            self.command.fill_hold(est.q if sv.entered else None)  # the posture at entry (or landed)
            return
        self._update_model(est)
        ref, spec = self.behaviour.reference(mode, was, est, frozen, self.health.heightmap)
        self._servo(ref, spec)

    def _update_model(self, est) -> None:
        """The rigid-body model at the estimated state ``est``."""
        self.q_pin[:], self.v_pin[:] = robot.pinocchio_state(est.p_WB, est.quat_WB, est.v_WB_W, est.w_WB_B,
                                                             est.q, est.qd, self.model.ordering)
        self.model.update(self.q_pin, self.v_pin)

    def _servo(self, ref: WholeBodyReference, spec: ControllerSpec) -> None:
        """``ref`` through the whole-body controller ``spec`` (model updated), commanded."""
        normals = self.health.ground_normals()
        out = self.wbc.compute(ref, spec, normals)  # eqs. 4, 6, 7, 9
        self.health.measure_friction(ref.stance, normals)
        self.command.fill_servo(out)

    def _publish_command(self, now_ns: int) -> None:
        # Re-enable a frozen robot only while our own inputs are healthy, and not one that
        # another live host commands (a second daemon must not take it: docs/lcm.md).
        reenable = self.health.was_frozen and self.healthy and self.health.may_take_over(now_ns)
        self.command.publish(now_ns, self.health.last_state, reenable=reenable)
        self.health.link.on_command(self.command.seq, self.command.msg.state_utime)

    def _log_ignored_requests(self) -> None:
        """An operator START / STAND that arrives in SAFE is not acted on (nor kept for later:
        a walk must not start by itself when a fault clears), nor a STOP unless a stall's walk
        is to resume (supervisor: kept); say so."""
        r, sv = self.requests, self.supervisor
        stop = r.stop and sv.resume_mode != Mode.STOPPING
        if sv.mode == Mode.SAFE and (r.start or r.stand or stop):
            names = [n for n, asked in (("start", r.start), ("stand", r.stand), ("stop", stop)) if asked]
            log.warning("operator %s ignored: SAFE (faults %s); send it again when the fault clears",
                        "/".join(names), fault_names(sv.faults.active) or "-")

    def close(self) -> None:
        """Abandon a plan being made."""
        self.walker.close()

    def step(self, pacer: rate.Pacer, wait_fn: rate.WaitFn) -> None:
        """One loop iteration without the process shell (signals, reload, sd_notify, GC):
        ``pacer.wait(wait_fn)``, :meth:`tick`, the status, ``pacer.tick_done()``.

        For callers that own the loop and the transport, e.g.
        ``lddaemon.harness.lockstep.lockstep_pair`` (simulator and daemon in one thread over memq://).
        """
        timing = pacer.wait(wait_fn)
        self.tick_and_report(time.monotonic_ns(), pacer, timing)
        pacer.tick_done()

    def tick_and_report(self, now_ns: int, pacer: rate.Pacer, timing: rate.TickTiming) -> None:
        """:meth:`tick` (command published) then the status with the pacer's timing."""
        self.tick(now_ns, overran=pacer.last_overran)
        try:
            self.status.publish(now_ns, self.tick_count, pacer, timing)
        except Exception:  # noqa: BLE001 - reporting never kills the loop: CONTROL_ERROR next tick
            if not self._control_failed:
                log.exception("status report failed")
            self._control_failed = True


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
    if lockstep:
        pacer = rate.LockstepPacer(daemon.state_in, period_ns, timeout_s=max(0.1, 10 * d.period_s))
    else:
        lock = (None if d.state_lock is None else
                rate.PhaseLock(daemon.state_in, period_ns, round(d.state_lock.late_ms * rate.NS_PER_MS),
                               round(d.state_lock.window_ms * rate.NS_PER_MS)))
        pacer = rate.RateKeeper(period_ns, phase_lock=lock)
    log.info("lddaemon running: %s, %s, controller %s, %s", tp.url,
             "lockstep" if lockstep else f"{1 / d.period_s:.0f} Hz", daemon.operator.spec.name,
             "stands up and walks by itself (behaviour.auto_walk)" if d.behaviour.auto_walk
             else "stands up by itself, then waits for START or GOTO (behaviour.auto_stand)"
             if d.behaviour.auto_stand else "waits for STAND, START or GOTO")
    # Other threads (the planner process's reader) take the GIL in short bursts; a short
    # switch interval lets the loop thread take it back within 0.5 ms, not 5 ms.
    sys.setswitchinterval(PLANNER_SWITCH_INTERVAL_S)
    rate.gc_freeze_after_startup()
    loop_t = 0.0
    slow = slow_ticks.SlowTicks(d.period_s * 1e3)
    # Real time: drain no longer than the wait has left, a backlog waits for the next slack.
    wait_fn = tp.drain if lockstep else tp.drain_within
    try:
        while not (stop.is_set() or signals.stop.is_set()):
            previous_compute_ms = pacer.last_compute_ms
            timing = pacer.wait(wait_fn)
            now_ns = time.monotonic_ns()
            if not lockstep:
                slow.observe(timing, previous_compute_ms, now_ns)
            if timing.timed_out:
                # Lockstep: the simulator steps only on our command. Until it has been
                # silent for LOCKSTEP_STALE_S of wall time, resend the last command (it
                # may have been lost) instead of running a tick: control time must not
                # advance without a state, or runs would depend on the machine's load.
                silent_s = (now_ns - daemon.state_in.recv_ns) / rate.NS_PER_S
                if daemon.health.last_state is not None and silent_s < LOCKSTEP_STALE_S:
                    daemon.command.resend()
                    continue
            elif lockstep and daemon.health.take_repeated_state():
                daemon.command.resend()  # the simulator re-asked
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
        daemon.command.fill_safe(daemon.health.last_state)
        daemon._publish_command(time.monotonic_ns())
        daemon.close()
        log.info("stopped after %d ticks (%d started late: slow tick lines); safe command published",
                 daemon.tick_count, slow.count)
        log.info("inputs dropped: %s | %s", tp.rejected_summary(), daemon.health.streams.summary())
        tp.close()
    return 0
